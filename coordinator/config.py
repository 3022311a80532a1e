"""``RunConfig``: everything that defines a run, validated before anything is written.

A run is reproducible from its config and seed alone, so the config is stored whole in the
database. Presets are starting points overridden key by key (``--set population_size=50``);
an invalid value is refused with the field path and the rule, never half-applied.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from robofarm.coordinator.limits import Limits
from robofarm.worker.presets import PRESETS


def _not_a_bool(value: object) -> object:
    """JSON ``true`` is no count: pydantic would read it as 1 (``{"seed": false}`` as seed
    0), so booleans are refused where a whole number is meant."""
    if isinstance(value, bool):
        raise ValueError(f"must be a whole number, not a boolean ({str(value).lower()})")
    return value


class MutationConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    sigma: float = Field(0.1, ge=0.0, le=1.0)
    p_add: float = Field(0.45, ge=0.0, le=1.0)
    p_remove: float = Field(0.45, ge=0.0, le=1.0)
    p_toggle_phase: float = Field(0.10, ge=0.0, le=1.0)
    max_changed: int = Field(3, ge=1, le=20)

    _no_bool = field_validator("max_changed", mode="before")(lambda v: _not_a_bool(v))

    @model_validator(mode="after")
    def _probabilities_sum_to_one(self) -> MutationConfig:
        total = self.p_add + self.p_remove + self.p_toggle_phase
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"p_add + p_remove + p_toggle_phase must be 1, got {total:g}")
        return self


class RunConfig(BaseModel):
    """A run of the paper's algorithm. Defaults are the ``paper`` preset (DESIGN.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(0, ge=0, le=2**63 - 1)
    population_size: int = Field(200, ge=2, le=100_000)
    offspring_size: int = Field(200, ge=1, le=100_000)
    tournament_size: int = Field(20, ge=1, le=100_000)
    survivor_selection: Literal["elitist", "generational"] = "elitist"
    learning_budget: int = Field(30, ge=1, le=10_000)
    inheritance: Literal["darwinian", "lamarckian"] = "darwinian"
    max_evaluations: int | None = Field(1_000_000, ge=1)
    generations: int | None = Field(None, ge=0)
    physics: Literal["paper", "fast", "paper-v1", "fast-v1"] = "paper"
    terrain: Literal["rough", "flat"] = "rough"
    budget_rule: Literal["paper", "strict"] = "paper"
    duration: float = Field(30.0, gt=0.0, le=600.0)
    # The paper's size rule (robot.size): random genomes grow to a target drawn from
    # min_initial_size to max_size - 1 (its rng.integers(15, 20)); max_size is its
    # MAX_NUMBER_OF_MODULES, so an addition is kept while the genome stays below
    # 1.1 x max_size (21 modules for 20). The builder stops at 21 built modules whatever
    # max_size says: larger genomes are valid, their extra modules are not built.
    min_initial_size: int = Field(15, ge=1, le=200)
    max_size: int = Field(20, ge=2, le=200)
    mutation: MutationConfig = MutationConfig()

    _no_bool = field_validator(
        "seed",
        "population_size",
        "offspring_size",
        "tournament_size",
        "learning_budget",
        "max_evaluations",
        "generations",
        "min_initial_size",
        "max_size",
        mode="before",
    )(lambda v: _not_a_bool(v))

    @model_validator(mode="after")
    def _consistent(self) -> RunConfig:
        if self.max_evaluations is None and self.generations is None:
            raise ValueError("set max_evaluations or generations (the run's budget)")
        if self.min_initial_size >= self.max_size:
            raise ValueError(
                "min_initial_size must be below max_size (initial genomes grow to a size "
                "drawn from min_initial_size to max_size - 1)"
            )
        if self.survivor_selection == "generational" and self.offspring_size < self.population_size:
            raise ValueError(
                "generational selection needs offspring_size >= population_size "
                "(offspring replace the whole population)"
            )
        if self.max_evaluations is not None and self.max_evaluations < self.initial_evaluations:
            raise ValueError(
                f"max_evaluations ({self.max_evaluations}) is below the initial population's "
                f"{self.initial_evaluations} evaluations"
            )
        if self.physics not in PRESETS:
            raise ValueError(f"physics must be one of {', '.join(PRESETS)}")
        if PRESETS[self.physics].model == "v1" and self.terrain != "rough":
            raise ValueError(f"terrain: {self.physics} has only its rough corridor")
        return self

    @property
    def initial_evaluations(self) -> int:
        return self.population_size * self.learning_budget

    def evaluations_after(self, generation: int) -> int:
        """Function evaluations used once ``generation`` is complete, the initial one included."""
        return self.initial_evaluations + generation * self.offspring_size * self.learning_budget

    @property
    def last_generation(self) -> int:
        """The index of the final generation (0 is the initial population).

        With an evaluation budget and the ``paper`` rule, as the paper's code counts:
        ``int(max_evaluations / (budget x offspring))`` generations after the initial one
        (``main.py:107-117, 308``), so 1,000,000 gives generations 0..166 with learning 30
        (167 populations, 1,002,000 evaluations) and 0..5,000 without. The ``strict`` rule,
        which runs recorded before carry, stops at the last generation whose evaluations
        still fit: 165 and 4,999.
        """
        limits: list[int] = []
        if self.generations is not None:
            limits.append(self.generations)
        if self.max_evaluations is not None:
            per = self.offspring_size * self.learning_budget
            if self.budget_rule == "paper":
                limits.append(self.max_evaluations // per)
            else:
                limits.append((self.max_evaluations - self.initial_evaluations) // per)
        return min(limits)


PRESET_OVERRIDES: dict[str, dict[str, Any]] = {
    "paper": {},
    "quick": {
        "population_size": 12,
        "offspring_size": 12,
        "tournament_size": 4,
        "learning_budget": 5,
        "max_evaluations": None,
        "generations": 4,
        "physics": "fast",
        "duration": 8.0,
    },
}


@dataclass(frozen=True, slots=True)
class ConfigIssue:
    """One broken rule: where in the config (``("mutation", "sigma")``; empty for a rule
    between fields) and what the rule is. Kept apart from the message so that the API can
    point at the request field that caused it, where the CLI prints one line."""

    path: tuple[str | int, ...]
    message: str
    kind: str = "value_error"

    def __str__(self) -> str:
        return f"{'.'.join(str(p) for p in self.path) or 'config'}: {self.message}"


class ConfigError(ValueError):
    """An invalid run configuration; the message names each bad field path and rule.

    ``issues`` holds the same, one rule each, for callers that report fields separately;
    errors about an input that is not a config key (a ``--set`` without ``=``, an unreadable
    file) have none.
    """

    def __init__(self, message: str, *, issues: Sequence[ConfigIssue] = ()) -> None:
        super().__init__(message)
        self.issues: tuple[ConfigIssue, ...] = tuple(issues)

    @classmethod
    def of(cls, issues: Sequence[ConfigIssue]) -> ConfigError:
        return cls("; ".join(str(issue) for issue in issues), issues=issues)


def _issues(error: ValidationError) -> list[ConfigIssue]:
    return [
        ConfigIssue(
            path=tuple(item["loc"]),
            message=item["msg"].removeprefix("Value error, "),
            kind=item["type"],
        )
        for item in error.errors()
    ]


MAX_VALUE_DEPTH = 32
"""How deep a config value may nest: no field goes past two levels, and a deeper value
would only cost recursion (copying, validating) before being refused anyway."""


def parse_value(text: str) -> Any:
    """A ``--set`` value: JSON when it parses (numbers, null, true), else the plain string.
    Raises ``ConfigError`` for JSON nested too deep or an integer Python cannot convert."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        return text
    except RecursionError:
        raise ConfigError(f"nested more than {MAX_VALUE_DEPTH} levels") from None
    except ValueError:  # an integer of more than 4,300 digits
        raise ConfigError("an integer of more than 4,300 digits") from None
    if _depth(value) > MAX_VALUE_DEPTH:
        raise ConfigError(f"nested more than {MAX_VALUE_DEPTH} levels")
    return value


def _depth(value: object) -> int:
    """Nesting depth of a JSON value (0 for a scalar), without recursion."""
    deepest = 0
    stack: list[tuple[object, int]] = [(value, 0)]
    while stack:
        item, level = stack.pop()
        deepest = max(deepest, level)
        if level > MAX_VALUE_DEPTH:
            break
        if isinstance(item, dict):
            stack.extend((child, level + 1) for child in item.values())
        elif isinstance(item, list | tuple):
            stack.extend((child, level + 1) for child in item)
    return deepest


def build_config(
    *,
    preset: str = "paper",
    base: dict[str, Any] | None = None,
    overrides: dict[str, Any] | None = None,
    limits: Limits | None = None,
) -> RunConfig:
    """Preset, then a config file's keys, then ``key=value`` overrides (dotted for nesting).

    A new run must also keep within ``limits`` (default: ``Limits.from_env()``, the farm's
    settings), and may give one budget only: ``generations`` and ``max_evaluations`` both
    set by the caller would leave one of them silently ignored, so that is refused.
    """
    if preset not in PRESET_OVERRIDES:
        rule = f"must be one of {', '.join(PRESET_OVERRIDES)}, got {preset!r}"
        raise ConfigError.of([ConfigIssue(("preset",), rule)])
    data: dict[str, Any] = json.loads(json.dumps(PRESET_OVERRIDES[preset]))
    for source in (base or {}, overrides or {}):
        for key, value in source.items():
            if _depth(value) > MAX_VALUE_DEPTH:
                rule = f"nested more than {MAX_VALUE_DEPTH} levels"
                raise ConfigError.of([ConfigIssue(tuple(key.split(".")), rule)])
            target = data
            parts = key.split(".")
            for part in parts[:-1]:
                nested = target.setdefault(part, {})
                if not isinstance(nested, dict):
                    issue = ConfigIssue(tuple(parts), f"{part} is not a section")
                    raise ConfigError(f"{key}: {part} is not a section", issues=[issue])
                target = nested
            target[parts[-1]] = copy.deepcopy(value)  # the caller's dicts stay theirs
    try:
        config = RunConfig.model_validate(data)
    except ValidationError as error:
        raise ConfigError.of(_issues(error)) from None
    given = {
        key
        for source in (base or {}, overrides or {})
        for key, v in source.items()
        if v is not None
    }
    if {"generations", "max_evaluations"} <= given:
        rule = (
            "set one budget, not both: generations and max_evaluations were given "
            f"({config.generations} and {config.max_evaluations}); set the other to null"
        )
        raise ConfigError.of([ConfigIssue((), rule)])
    try:
        farm = Limits.from_env() if limits is None else limits
    except ValueError as error:
        raise ConfigError(str(error)) from None
    issues = farm.issues(config)
    if issues:
        raise ConfigError.of(issues)
    return config
