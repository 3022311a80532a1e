"""``Limits``: what one run may ask of the farm, checked when a run is made.

A config can be valid and still hold a shared farm for weeks (a 100,000-robot population,
a budget of 10**9 evaluations, 10-minute trials), so new runs are also checked against
limits an operator sets (``ROBOFARM_MAX_POPULATION``, ``ROBOFARM_MAX_EVALUATIONS``,
``ROBOFARM_MAX_DURATION``; defaults fit the paper's runs with room to spare). The body size
cap is no setting: the builder never builds more than ``robot.MAX_BUILT_MODULES`` modules,
so a ``max_size`` above the paper's 20 only grows genome parts that are never built.

Limits apply to new runs only (``build_config``): a run already stored keeps loading with
``RunConfig.model_validate``, so lowering a limit never makes the database unreadable.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from robofarm.robot.size import PAPER_MAX_MODULES

if TYPE_CHECKING:
    from robofarm.coordinator.config import ConfigIssue, RunConfig

ENV_MAX_POPULATION = "ROBOFARM_MAX_POPULATION"
ENV_MAX_EVALUATIONS = "ROBOFARM_MAX_EVALUATIONS"
ENV_MAX_DURATION = "ROBOFARM_MAX_DURATION"


@dataclass(frozen=True, slots=True, kw_only=True)
class Limits:
    """The most a new run may ask: robots per population (and offspring per generation),
    function evaluations over the whole run, and simulated seconds per trial."""

    max_population: int = 1_000
    max_evaluations: int = 2_000_000
    max_duration: float = 120.0

    def __post_init__(self) -> None:
        for name in ("max_population", "max_evaluations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be a whole number >= 1, got {value!r}")
        duration = self.max_duration
        if isinstance(duration, bool) or not isinstance(duration, int | float):
            raise ValueError(f"max_duration: must be a number of seconds, got {duration!r}")
        if not math.isfinite(duration) or duration <= 0:
            raise ValueError(f"max_duration: must be a finite number > 0, got {duration!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """The limits the environment sets, the defaults elsewhere; a bad value is a
        ``ValueError`` naming the variable."""
        env = os.environ if environ is None else environ
        values: dict[str, int | float] = {}
        for var, field, kind in (
            (ENV_MAX_POPULATION, "max_population", int),
            (ENV_MAX_EVALUATIONS, "max_evaluations", int),
            (ENV_MAX_DURATION, "max_duration", float),
        ):
            text = env.get(var, "").strip()
            if not text:
                continue
            try:
                values[field] = kind(text)
            except ValueError:
                raise ValueError(f"{var}={text!r}: must be a number") from None
        try:
            return cls(**values)  # type: ignore[arg-type]
        except ValueError as error:
            field = str(error).split(":", 1)[0]
            names = {"max_population": ENV_MAX_POPULATION, "max_evaluations": ENV_MAX_EVALUATIONS}
            raise ValueError(f"{names.get(field, ENV_MAX_DURATION)}: {error}") from None

    def describe(self) -> str:
        """The limits in words, for the OpenAPI description and the README."""
        return (
            f"population_size and offspring_size at most {self.max_population:,} "
            f"(${ENV_MAX_POPULATION}); at most {self.max_evaluations:,} function "
            f"evaluations per run (${ENV_MAX_EVALUATIONS}); duration at most "
            f"{self.max_duration:g} s per trial (${ENV_MAX_DURATION}); max_size at most "
            f"{PAPER_MAX_MODULES} modules (the builder's cap)"
        )

    def issues(self, config: RunConfig) -> list[ConfigIssue]:
        """Each limit ``config`` breaks, with the field and the rule."""
        from robofarm.coordinator.config import ConfigIssue

        found: list[ConfigIssue] = []
        if config.max_size > PAPER_MAX_MODULES:
            found.append(
                ConfigIssue(
                    ("max_size",),
                    f"must be at most {PAPER_MAX_MODULES}, the body size cap (the builder "
                    f"builds at most {PAPER_MAX_MODULES + 1} modules, the core included), "
                    f"got {config.max_size}",
                    "less_than_equal",
                )
            )
        for name in ("population_size", "offspring_size"):
            value = getattr(config, name)
            if value > self.max_population:
                found.append(
                    ConfigIssue(
                        (name,),
                        f"must be at most {self.max_population:,} on this farm "
                        f"(${ENV_MAX_POPULATION}), got {value:,}",
                        "less_than_equal",
                    )
                )
        if config.duration > self.max_duration:
            found.append(
                ConfigIssue(
                    ("duration",),
                    f"must be at most {self.max_duration:g} s on this farm "
                    f"(${ENV_MAX_DURATION}), got {config.duration:g}",
                    "less_than_equal",
                )
            )
        total = config.evaluations_after(config.last_generation)
        if total > self.max_evaluations:
            field = "max_evaluations" if config.generations is None else "generations"
            found.append(
                ConfigIssue(
                    (field,),
                    f"the run would use {total:,} function evaluations, over this farm's "
                    f"{self.max_evaluations:,} per run (${ENV_MAX_EVALUATIONS})",
                    "less_than_equal",
                )
            )
        return found
