"""What a plan of runs will cost before it is made: its evaluations and the CPU-hours
they take, so that ``robofarm study create`` (and ``POST /studies``) can say so and ask
for ``--yes`` above the threshold every job keeps to (``experiments.posthoc``).

Nothing of a new study has run, so no rate is measured: each evaluation is estimated
from its run's physics preset and trial length (``worker.presets.estimated_trial_seconds``,
timed by ``robofarm bench sim``). Rows only, no MuJoCo: the estimate is a lookup.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from robofarm.coordinator.config import RunConfig
from robofarm.db import TERMINAL_RUN_STATUSES, RunRow
from robofarm.experiments.posthoc import cpu_hours, needs_yes
from robofarm.worker.presets import estimated_trial_seconds

__all__ = ["RunsCost", "runs_cost", "runs_left_cost"]


@dataclass(frozen=True, slots=True, kw_only=True)
class RunsCost:
    runs: int
    evaluations: int
    """Every run's evaluations to its last generation, the initial population's included."""
    cpu_seconds: float
    """Their estimated CPU seconds: each run's evaluations at its own preset's rate."""

    @property
    def seconds_per_evaluation(self) -> float | None:
        return self.cpu_seconds / self.evaluations if self.evaluations else None

    @property
    def cpu_hours(self) -> float | None:
        return cpu_hours(self.evaluations, self.seconds_per_evaluation)

    @property
    def needs_yes(self) -> bool:
        return needs_yes(self.evaluations, self.cpu_hours)

    def cost_line(self) -> str:
        """One line: the runs, their evaluations and the CPU-hours estimated for them."""
        head = f"{self.runs:,} runs, {self.evaluations:,} evaluations"
        if self.seconds_per_evaluation is None or self.cpu_hours is None:
            return head
        digits = 0 if self.cpu_hours >= 10 else 2
        return (
            f"{head}: about {self.cpu_hours:,.{digits}f} CPU-hours at an estimated "
            f"{self.seconds_per_evaluation:.4g} s per evaluation (from the physics presets' "
            "timings in docs/benchmarks.md; the learner's own time not included)"
        )


def runs_cost(configs: Sequence[RunConfig]) -> RunsCost:
    """The cost of driving each of ``configs`` to its end."""
    evaluations = 0
    seconds = 0.0
    for config in configs:
        count = config.evaluations_after(config.last_generation)
        evaluations += count
        seconds += count * estimated_trial_seconds(config.physics, config.duration)
    return RunsCost(runs=len(configs), evaluations=evaluations, cpu_seconds=seconds)


def runs_left_cost(rows: Sequence[RunRow]) -> RunsCost:
    """What is left of ``rows`` (stored runs, some under way): each unfinished run's
    evaluations still to come, at its own preset's rate; ended runs cost nothing more.
    A batch job is sized from this (``robofarm slurm``), since a study half done needs
    half the jobs."""
    evaluations = 0
    seconds = 0.0
    left = 0
    for row in rows:
        if row.status in TERMINAL_RUN_STATUSES:
            continue
        config = RunConfig.model_validate(row.config)
        count = max(0, config.evaluations_after(config.last_generation) - row.evaluations)
        left += 1
        evaluations += count
        seconds += count * estimated_trial_seconds(config.physics, config.duration)
    return RunsCost(runs=left, evaluations=evaluations, cpu_seconds=seconds)
