"""Conditions: the runs that share a configuration, apart from their seed.

The paper's study is 4 configurations x 12 seeds; a database may hold any mix. Rather than
asking which keys make a condition, the keys are read off the runs themselves: every config
key whose value differs between the selected runs, except ``seed`` (what repetitions
differ in). So a report of the paper's 48 runs groups by ``survivor_selection`` and
``learning_budget`` with no flags, and a study of anything else groups by what it varied.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from robofarm.analysis.load import RunData

__all__ = [
    "BUDGET_KEYS",
    "IGNORED_KEYS",
    "MISSING",
    "Condition",
    "config_order",
    "flatten_config",
    "format_value",
    "group_conditions",
    "shared_config",
    "varying_keys",
]

IGNORED_KEYS: Final = frozenset({"seed"})
"""Config keys that tell repetitions apart, not conditions."""

BUDGET_KEYS: Final = frozenset({"generations", "max_evaluations", "budget_rule"})
"""Config keys that say how long a run goes, never what it is: a run stopped early (or
given a smaller budget to finish a study in time) stays in its condition. They still
make a condition when asked for by name (``--by generations``)."""


class _Missing:
    """A key absent from a run's config (a run stored by an older robofarm)."""

    def __repr__(self) -> str:
        return "MISSING"


MISSING: Final = _Missing()


def flatten_config(config: Mapping[str, Any], *, prefix: str = "") -> dict[str, Any]:
    """Nested sections as dotted keys (``mutation.sigma``), so a change inside a section
    is a condition key like any other and reads as ``--set`` does."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_config(value, prefix=f"{name}."))
        else:
            flat[name] = value
    return flat


@functools.cache
def _key_rank() -> dict[str, int]:
    """Position of each key in ``RunConfig``, nested sections flattened."""
    from robofarm.coordinator.config import RunConfig

    return {key: index for index, key in enumerate(flatten_config(RunConfig().model_dump()))}


def config_order(keys: Iterable[str]) -> list[str]:
    """``keys`` in ``RunConfig``'s order (``survivor_selection`` before
    ``learning_budget``), keys it does not know after them alphabetically. The stored
    order cannot serve: PostgreSQL's ``jsonb`` keeps keys sorted by length, SQLite as
    written, and one database must report like the other."""
    rank = _key_rank()
    return sorted(set(keys), key=lambda k: (rank.get(k, len(rank)), k))


def _canonical(value: object) -> str:
    """A value's identity for grouping: JSON, so 30 and 30.0 (one JSON number) are equal
    and lists compare by content."""
    if value is MISSING:
        return "\0missing"
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return json.dumps(value, sort_keys=True)


def format_value(value: object) -> str:
    """A value as ``--set`` would take it: strings bare, everything else as JSON."""
    if value is MISSING:
        return "(unset)"
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True)


def _order(value: object) -> tuple[int, float, str]:
    """Numbers numerically (learning 1 before 30), then strings, then the rest."""
    if isinstance(value, bool) or value is None or value is MISSING:
        return (2, 0.0, _canonical(value))
    if isinstance(value, int | float):
        return (0, float(value), "")
    if isinstance(value, str):
        return (1, 0.0, value)
    return (2, 0.0, _canonical(value))


def varying_keys(runs: Sequence[RunData]) -> tuple[str, ...]:
    """Config keys whose value is not the same in every run, ``seed`` and the budget keys
    aside, in ``config_order``."""
    flats = [flatten_config(run.config) for run in runs]
    varying = []
    for key in config_order(k for flat in flats for k in flat):
        if key in IGNORED_KEYS or key in BUDGET_KEYS:
            continue
        values = {_canonical(flat.get(key, MISSING)) for flat in flats}
        if len(values) > 1:
            varying.append(key)
    return tuple(varying)


def shared_config(runs: Sequence[RunData]) -> dict[str, Any]:
    """The config every run has in common (``seed`` aside): what a report states once."""
    if not runs:
        return {}
    flats = [flatten_config(run.config) for run in runs]
    first = flats[0]
    return {
        key: first[key]
        for key in config_order(first)
        if key not in IGNORED_KEYS
        and len({_canonical(flat.get(key, MISSING)) for flat in flats}) == 1
    }


@dataclass(frozen=True, slots=True, kw_only=True)
class Condition:
    """One configuration and its repetitions. ``values`` pairs with ``keys``."""

    keys: tuple[str, ...]
    values: tuple[Any, ...]
    runs: tuple[RunData, ...]

    @property
    def label(self) -> str:
        """``survivor_selection=generational, learning_budget=30``; ``all runs`` when the
        runs differ only in their seeds."""
        if not self.keys:
            return "all runs"
        pairs = zip(self.keys, self.values, strict=True)
        return ", ".join(f"{key}={format_value(value)}" for key, value in pairs)

    @property
    def run_ids(self) -> tuple[int, ...]:
        return tuple(run.id for run in self.runs)


def group_conditions(
    runs: Sequence[RunData], *, by: Sequence[str] | None = None
) -> tuple[Condition, ...]:
    """The runs grouped by the config keys ``by`` (``--by``; a study's factors), else by
    those that vary between them (``varying_keys``), conditions ordered by their values
    (numbers numerically) and runs within one by id: the same database always gives the
    same order, so reports are reproducible. A key of ``by`` that no run has is an error
    naming ``--by``."""
    keys = varying_keys(runs) if by is None else _known_keys(runs, by)
    groups: dict[tuple[str, ...], tuple[tuple[Any, ...], list[RunData]]] = {}
    for run in sorted(runs, key=lambda r: r.id):
        flat = flatten_config(run.config)
        values = tuple(flat.get(key, MISSING) for key in keys)
        identity = tuple(_canonical(v) for v in values)
        groups.setdefault(identity, (values, []))[1].append(run)
    ordered = sorted(groups.values(), key=lambda item: tuple(_order(v) for v in item[0]))
    return tuple(
        Condition(keys=keys, values=values, runs=tuple(members)) for values, members in ordered
    )


def _known_keys(runs: Sequence[RunData], by: Sequence[str]) -> tuple[str, ...]:
    known = {key for run in runs for key in flatten_config(run.config)}
    keys: list[str] = []
    for key in by:
        if key in IGNORED_KEYS:
            raise ValueError(f"--by: {key}: repetitions differ in it; it makes no condition")
        if key not in known:
            raise ValueError(f"--by: {key}: no run has this config key")
        if key not in keys:
            keys.append(key)
    return tuple(keys)
