"""How many runs one coordinator drives at once on a farm.

One run keeps a farm busy only while its generation has tasks left to start: at its
generational barrier, the CPUs its last tasks leave idle wait for the slowest one. Runs
driven together share the CPUs (``coordinator.dispatch.CpuSlots``), so those CPUs go to
the other runs' tasks. ``auto`` adds runs while the generations of those driven hold
fewer than ``AUTO_TASKS_PER_CPU`` tasks per CPU of the farm: on the paper's 200-robot
generations that is 1 run up to 33 CPUs, 2 at 64 and 8 at 256, where ``robofarm bench
farm`` projects about 0.9 of the CPUs busy with the tasks sent longest first (one run
alone: 0.82 at 64 CPUs, 0.33 at 256). The farm's CPUs are asked again at every claim, so a
node that joins makes room for more runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

AUTO: Final = "auto"
AUTO_TASKS_PER_CPU: Final = 6
AUTO_MAX_RUNS: Final = 16
"""Beyond this, more runs at once add database load and memory, not busy CPUs."""


def parse_concurrent_runs(text: str) -> int | None:
    """``auto`` (None) or a whole number >= 1, as ``--concurrent-runs`` takes it."""
    if text.strip().lower() == AUTO:
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"expected {AUTO} or a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise ValueError(f"expected {AUTO} or a whole number >= 1, got {value}")
    return value


def shown(runs: int | None) -> str:
    return AUTO if runs is None else str(runs)


def tasks_per_generation(config: Mapping[str, object]) -> int:
    """A run's robots per generation after the first: its offspring (200 in the paper)."""
    value = config.get("offspring_size", config.get("population_size", 1))
    return value if isinstance(value, int) and value > 0 else 1


@dataclass(frozen=True, slots=True, kw_only=True)
class RunsAtOnce:
    """A fixed number of runs at once, or (``fixed`` None) as many as fill the farm."""

    fixed: int | None

    def __post_init__(self) -> None:
        if self.fixed is not None and self.fixed < 1:
            raise ValueError(f"fixed: must be >= 1 or None (auto), got {self.fixed}")

    def room(self, *, driving: Sequence[int], cpus: int) -> bool:
        """Whether to claim another run, given the tasks per generation of those
        ``driving`` and the farm's ``cpus``."""
        if self.fixed is not None:
            return len(driving) < self.fixed
        if not driving:
            return True
        return len(driving) < AUTO_MAX_RUNS and sum(driving) < AUTO_TASKS_PER_CPU * cpus

    def expected(self, *, tasks: int, cpus: int) -> int:
        """Runs at once on ``cpus`` when every run has ``tasks`` per generation."""
        if self.fixed is not None:
            return self.fixed
        return max(1, min(AUTO_MAX_RUNS, math.ceil(AUTO_TASKS_PER_CPU * cpus / max(1, tasks))))
