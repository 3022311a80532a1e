"""A study: the paper's unit of work, a named design of runs rather than one run.

A design is a base config (a preset and overrides of it, as ``robofarm run --preset P
--set K=V``), factors with their levels, and seeds; every combination of levels is a
condition, and each condition runs once per seed. It is read from a TOML file or named
as a preset (``paper-study``), validated whole, and only then turned into runs, so that a
bad level is refused before anything is written: ``StudyError`` names the field of the
design (``factors.learning_budget``) and the rule.

Like ``robofarm.coordinator.launch`` this imports pydantic and the presets only: never Ray, MuJoCo
or the database layer, so that queueing the paper's 48 runs takes a fraction of a second.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from robofarm.coordinator.config import PRESET_OVERRIDES, ConfigError, RunConfig, build_config

__all__ = [
    "STUDY_PRESETS",
    "Condition",
    "StudyDesign",
    "StudyError",
    "StudyRun",
    "condition_label",
    "design_of",
    "factor_keys",
    "parse_design",
    "read_design",
    "study_preset",
]

_MAX_RUNS: Final = 10_000
"""More runs than any farm drives in a study; a design above it is a typo (a seed range)."""

_KEYS: Final = ("name", "preset", "seeds", "base", "factors")


class StudyError(ValueError):
    """A bad study design: ``field`` is where in the design (``factors.learning_budget``,
    ``seeds``), ``rule`` what is wrong; ``str()`` is the one line the CLI prints."""

    def __init__(self, field: str, rule: str) -> None:
        super().__init__(f"{field}: {rule}")
        self.field = field
        self.rule = rule


def condition_label(levels: Mapping[str, Any]) -> str:
    """``survivor_selection=elitist, learning_budget=30``: the factors in design order."""
    return ", ".join(f"{key}={_show(value)}" for key, value in levels.items())


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


@dataclass(frozen=True, slots=True, kw_only=True)
class Condition:
    """One combination of the factors' levels."""

    levels: dict[str, Any]

    @property
    def label(self) -> str:
        return condition_label(self.levels)


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyRun:
    """One run a study creates: its condition, seed and whole validated config."""

    condition: Condition
    seed: int
    config: RunConfig


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyDesign:
    """A validated design; ``runs()`` gives its runs, conditions in order, seeds within."""

    name: str
    preset: str
    seeds: tuple[int, ...]
    base: dict[str, Any] = field(default_factory=dict)
    factors: dict[str, tuple[Any, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name.strip() or len(self.name) > 200:
            raise ValueError(f"name: must be 1-200 characters, got {self.name!r}")
        if self.preset not in PRESET_OVERRIDES:
            raise ValueError(f"preset: must be one of {', '.join(PRESET_OVERRIDES)}")
        if not self.seeds:
            raise ValueError("seeds: must name at least one seed")

    @property
    def conditions(self) -> list[Condition]:
        keys = list(self.factors)
        return [
            Condition(levels=dict(zip(keys, combination, strict=True)))
            for combination in itertools.product(*self.factors.values())
        ]

    def runs(self) -> list[StudyRun]:
        """Every run's config, validated; ``StudyError`` names the design's field of the
        first that is refused (a factor's level, a base key, the preset)."""
        out: list[StudyRun] = []
        for condition in self.conditions:
            config = self._config(condition)
            for seed in self.seeds:
                out.append(
                    StudyRun(
                        condition=condition,
                        seed=seed,
                        config=config.model_copy(update={"seed": seed}),
                    )
                )
        return out

    def _config(self, condition: Condition) -> RunConfig:
        overrides = dict(condition.levels)
        overrides["seed"] = self.seeds[0]
        try:
            return build_config(preset=self.preset, base=self.base, overrides=overrides)
        except ConfigError as error:
            raise self._located(error, condition) from None

    def _located(self, error: ConfigError, condition: Condition) -> StudyError:
        if not error.issues:
            return StudyError("base", str(error))
        issue = error.issues[0]
        names = [str(part) for part in issue.path]
        for key in condition.levels:
            if names[: len(key.split("."))] == key.split("."):
                shown = _show(condition.levels[key])
                return StudyError(f"factors.{key}", f"level {shown}: {issue.message}")
        for key in self.base:
            if names[: len(key.split("."))] == key.split("."):
                return StudyError(f"base.{key}", issue.message)
        where = ".".join(names) or "config"
        return StudyError("base", f"{where}: {issue.message} (under {condition.label})")

    def to_json(self) -> dict[str, Any]:
        """The design as stored in ``studies.design`` (and given back by the API); the
        factors are a list of ``{"name", "levels"}`` because their order makes the
        conditions' order and labels, and PostgreSQL's JSONB does not keep key order.
        ``design_of`` reads it back."""
        return {
            "name": self.name,
            "preset": self.preset,
            "seeds": list(self.seeds),
            "base": dict(self.base),
            "factors": [
                {"name": key, "levels": list(levels)} for key, levels in self.factors.items()
            ],
        }


def parse_design(data: Mapping[str, Any]) -> StudyDesign:
    """A design from a parsed TOML (or JSON) object, every field checked by name."""
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise StudyError(unknown[0], f"unknown key; a study has {', '.join(_KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise StudyError("name", "must be a non-empty string")
    if len(name) > 200:
        raise StudyError("name", "must be at most 200 characters")
    preset = data.get("preset", "paper")
    if preset not in PRESET_OVERRIDES:
        raise StudyError("preset", f"must be one of {', '.join(PRESET_OVERRIDES)}, got {preset!r}")
    base = _table(data, "base")
    if "seed" in base:
        raise StudyError("base.seed", "the seeds are the study's `seeds`")
    factors = _factors(_table(data, "factors"), base)
    seeds = _seeds(data.get("seeds"))
    count = len(seeds)
    for levels in factors.values():
        count *= len(levels)
    if count > _MAX_RUNS:
        raise StudyError("seeds", f"the design makes {count} runs, more than {_MAX_RUNS}")
    design = StudyDesign(name=name, preset=preset, seeds=seeds, base=base, factors=factors)
    for condition in design.conditions:
        if len(condition.label) > 200:  # runs.condition holds 200 characters
            raise StudyError(
                "factors", f"a condition's label is over 200 characters: {condition.label[:60]}..."
            )
    design.runs()  # every condition's config validated now, with the design's field named
    return design


def _table(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise StudyError(key, "must be a table of config keys")
    return dict(value)


def _factors(table: dict[str, Any], base: Mapping[str, Any]) -> dict[str, tuple[Any, ...]]:
    out: dict[str, tuple[Any, ...]] = {}
    for key, levels in table.items():
        where = f"factors.{key}"
        if key == "seed":
            raise StudyError(where, "the seeds are the study's `seeds`, not a factor")
        if key in base:
            raise StudyError(where, f"also set in [base]; give {key} in one place")
        if not isinstance(levels, list) or not levels:
            raise StudyError(where, "must be a non-empty list of levels")
        if any(isinstance(level, (dict, list)) for level in levels):
            raise StudyError(where, "levels must be single values (numbers, strings, booleans)")
        if len({repr(level) for level in levels}) != len(levels):
            raise StudyError(where, "levels must differ")
        out[key] = tuple(levels)
    return out


def _seeds(value: object) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise StudyError("seeds", "must be a non-empty list of whole numbers >= 0")
    for seed in value:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise StudyError("seeds", f"must be whole numbers >= 0, got {seed!r}")
    if len(set(value)) != len(value):
        raise StudyError("seeds", "must differ (a repeated seed repeats a run)")
    return tuple(value)


def read_design(path: str) -> StudyDesign:
    """A design from a TOML file; ``StudyError`` prefixed with the file's name."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as error:
        raise StudyError(path, f"cannot read ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise StudyError(path, f"not valid TOML ({error})") from None
    try:
        return parse_design(data)
    except StudyError as error:
        raise StudyError(f"{path}: {error.field}", error.rule) from None


STUDY_PRESETS: Final[dict[str, dict[str, Any]]] = {
    "paper-study": {
        "name": "paper",
        "preset": "paper",
        "seeds": list(range(1, 13)),
        "factors": {
            "survivor_selection": ["elitist", "generational"],
            # 1 sample: the robot is only evaluated with its inherited controller, which
            # is the paper's evolution-only condition (BO's first sample is that point).
            "learning_budget": [30, 1],
        },
    },
    "paper-reduced": {
        "name": "paper-reduced",
        "preset": "paper",
        "seeds": list(range(1, 9)),
        "base": {
            "population_size": 6,
            "offspring_size": 6,
            "tournament_size": 2,
            "max_evaluations": 1080,
            "physics": "fast",
            "duration": 5.0,
        },
        "factors": {
            "survivor_selection": ["elitist", "generational"],
            "learning_budget": [30, 1],
        },
    },
}
"""The shipped designs. ``paper-study`` is the paper's 2 x 2, 12 seeds each: 48 runs of
1,000,000 evaluations (about 35,000 CPU-hours under ``paper``). ``paper-reduced`` is the
same 2 x 2 under the same budget rule (equal function evaluations: 6 generations after the
initial one with learning, 180 without), scaled to run here in a few CPU-hours
(docs/reproduction.md gives the factors and why): population and offspring 6 for 200
(tournament 2 for 20), 1,080 evaluations for 1,000,000, 5-s trials for 30 under ``fast``
physics, and 8 seeds, the fewest at which one run out of order between two conditions
still leaves an exact two-sided Mann-Whitney p below the paper's 0.001."""


def study_preset(name: str) -> StudyDesign:
    if name not in STUDY_PRESETS:
        raise StudyError("--preset", f"must be one of {', '.join(STUDY_PRESETS)}, got {name!r}")
    return parse_design(STUDY_PRESETS[name])


def design_of(stored: Mapping[str, Any]) -> StudyDesign:
    """A stored design (``studies.design``, ``StudyDesign.to_json``) back as a design."""
    factors = {item["name"]: item["levels"] for item in stored.get("factors", [])}
    return parse_design({**stored, "factors": factors})


def factor_keys(designs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The factors of stored designs, in order, each once: the default grouping of a report."""
    keys: list[str] = []
    for stored in designs:
        for item in stored.get("factors", []):
            if item["name"] not in keys:
                keys.append(item["name"])
    return keys
