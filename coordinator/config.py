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
from robofarm.coordinator.run_presets import GENERATIONS_MEANING as GENERATIONS_MEANING
from robofarm.coordinator.run_presets import PRESET_OVERRIDES as PRESET_OVERRIDES
from robofarm.worker.presets import MAX_TRIAL_SECONDS, PRESETS


def _not_a_bool(value: object) -> object:
    """JSON ``true`` is no count: pydantic would read it as 1 (``{"seed": false}`` as seed
    0), so booleans are refused where a whole number is meant."""
    if isinstance(value, bool):
        raise ValueError(f"must be a whole number, not a boolean ({str(value).lower()})")
    return value


class MutationConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    sigma: float = Field(
        0.1,
        ge=0.0,
        le=1.0,
        description="standard deviation of the Gaussian noise added to every hinge parameter "
        "of a child (clipped to [0, 1])",
    )
    p_add: float = Field(
        0.45, ge=0.0, le=1.0, description="probability that the body operator adds modules"
    )
    p_remove: float = Field(
        0.45, ge=0.0, le=1.0, description="probability that the body operator removes modules"
    )
    p_toggle_phase: float = Field(
        0.10,
        ge=0.0,
        le=1.0,
        description="probability that the body operator flips the mirrored hinges' phase "
        "(the three probabilities sum to 1)",
    )
    max_changed: int = Field(
        3, ge=1, le=20, description="modules added or removed by one operator: 1 to this many"
    )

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

    seed: int = Field(
        0,
        ge=0,
        le=2**63 - 1,
        description="every random draw of the run (genomes, tournaments, mutations, learning) "
        "derives from it: same config and seed, same run",
    )
    population_size: int = Field(
        200,
        ge=2,
        le=100_000,
        description="robots in the population: the random initial one, and after each "
        "survivor selection",
    )
    offspring_size: int = Field(
        200, ge=1, le=100_000, description="children bred and evaluated in each generation"
    )
    tournament_size: int = Field(
        20,
        ge=1,
        le=100_000,
        description="robots drawn (with replacement) for the tournament that picks each "
        "child's parent",
    )
    survivor_selection: Literal["elitist", "generational"] = Field(
        "elitist",
        description="elitist: the best population_size of parents and children survive; "
        "generational: the children replace the population",
    )
    learning_budget: int = Field(
        30,
        ge=1,
        le=10_000,
        description="Bayesian-optimisation samples of each robot's controller, its genome's "
        "own parameters included (1: no learning)",
    )
    inheritance: Literal["darwinian", "lamarckian"] = Field(
        "darwinian",
        description="darwinian: a child starts from its parent's genome; lamarckian: from "
        "the genome with the parent's learned controller written into it",
    )
    max_evaluations: int | None = Field(
        1_000_000,
        ge=1,
        description="the run's budget in function evaluations (robots x learning samples, "
        "the initial population's included); with budget_rule paper the run evolves "
        "max_evaluations // (offspring_size x learning_budget) generations after the initial "
        "one; null: generations alone ends the run",
    )
    generations: int | None = Field(
        None,
        ge=0,
        description=GENERATIONS_MEANING
        + "; null: max_evaluations alone ends the run (with both, the earlier end)",
    )
    physics: Literal["paper", "fast", "paper-v1", "fast-v1"] = Field(
        "paper",
        description="the physics preset every trial runs under (paper: the paper's model, "
        "RK4 at 1 ms; fast: Euler at 1.25 ms, ranking robots as paper does; the -v1 ones: "
        "robofarm's first model)",
    )
    terrain: Literal["rough", "flat"] = Field(
        "rough", description="the ground: the paper's rough corridor or its flat strip"
    )
    budget_rule: Literal["paper", "strict"] = Field(
        "paper",
        description="how max_evaluations sets the last generation: paper, as the paper's code "
        "counts (it may spend one generation's evaluations more); strict: the last "
        "generation whose evaluations still fit",
    )
    duration: float = Field(
        30.0,
        gt=0.0,
        le=MAX_TRIAL_SECONDS,
        description=f"simulated seconds of each trial (above 0, at most {MAX_TRIAL_SECONDS:g})",
    )
    # The paper's size rule (robot.size): random genomes grow to a target drawn from
    # min_initial_size to max_size - 1 (its rng.integers(15, 20)); max_size is its
    # MAX_NUMBER_OF_MODULES, so an addition is kept while the genome stays below
    # 1.1 x max_size (21 modules for 20). The builder stops at 21 built modules whatever
    # max_size says: larger genomes are valid, their extra modules are not built.
    min_initial_size: int = Field(
        15,
        ge=1,
        le=200,
        description="the smallest size a random initial genome grows to (it draws a target "
        "from this to max_size - 1)",
    )
    max_size: int = Field(
        20,
        ge=2,
        le=200,
        description="the paper's size limit: a mutation's addition is kept while the genome "
        "stays below 1.1 x max_size modules",
    )
    mutation: MutationConfig = Field(
        MutationConfig(), description="the mutation of a child's genome"
    )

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


def config_keys() -> dict[str, str]:
    """Every config key, dotted for nesting (``mutation.sigma``), with what it means: the
    fields' descriptions, in the order a config is written."""
    keys: dict[str, str] = {}
    for name, field in RunConfig.model_fields.items():
        if name == "mutation":
            for inner, sub in MutationConfig.model_fields.items():
                keys[f"mutation.{inner}"] = sub.description or ""
        else:
            keys[name] = field.description or ""
    return keys


def preset_config(name: str) -> RunConfig:
    """The whole config a preset gives a run before any key is set (no farm limits
    applied: they judge a run, not a preset)."""
    if name not in PRESET_OVERRIDES:
        rule = f"must be one of {', '.join(PRESET_OVERRIDES)}, got {name!r}"
        raise ConfigError.of([ConfigIssue(("preset",), rule)])
    return RunConfig.model_validate(PRESET_OVERRIDES[name])


def unknown_key_message(path: Sequence[str | int]) -> str:
    """What is said of a key no config has: that, a close spelling if there is one, and
    every valid key, so that the fix is on the same line (pydantic's own "Extra inputs are
    not permitted" names neither)."""
    import difflib

    keys = list(config_keys())
    given = ".".join(str(part) for part in path)
    close = difflib.get_close_matches(given, keys, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"no such config key{hint} (valid keys: {', '.join(keys)})"


def _issues(error: ValidationError) -> list[ConfigIssue]:
    return [
        ConfigIssue(
            path=tuple(item["loc"]),
            message=(
                unknown_key_message(item["loc"])
                if item["type"] == "extra_forbidden"
                else item["msg"].removeprefix("Value error, ")
            ),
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
