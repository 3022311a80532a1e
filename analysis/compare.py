"""Pairwise comparisons of conditions at the end of their runs, as the paper reports them.

The paper tests differences between configurations with Mann-Whitney U tests (rank based:
no assumption that 12 runs' end values are normal). A p-value alone says nothing about how
large a difference is, so each test carries the Vargha-Delaney A12 effect size: the
probability that a run of the first condition ends higher than a run of the second.

Runs of equal seeds start from the same initial robots in every condition, so where seeds
pair the runs a Wilcoxon signed-rank test on the pairs is given beside it. Every test of one
metric on one axis is one family: Holm's step-down correction adjusts its p-values.

"The end" is where both conditions can be read: the last generation (or the largest
evaluation count) that every run of both reached. That is the paper's choice over
generations (166, as far as learning goes) and the fair one for runs still in progress.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Final, Literal

import numpy as np
from scipy import stats as scipy_stats

from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import FloatArray, RunData
from robofarm.analysis.stats import value_at_evaluations, value_at_generation

__all__ = [
    "AXES",
    "Axis",
    "Comparison",
    "a12",
    "common_end",
    "compare_conditions",
    "effect_magnitude",
    "holm",
    "mann_whitney",
    "wilcoxon_paired",
]

Axis = Literal["generation", "evaluations"]
AXES: Final[tuple[Axis, ...]] = ("generation", "evaluations")

_MAGNITUDES: Final = ((0.71, "large"), (0.64, "medium"), (0.56, "small"))
"""Vargha and Delaney's (2000) thresholds on max(A12, 1 - A12)."""


def _sample(name: str, values: Sequence[float] | FloatArray) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name}: must be a non-empty list of numbers")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: must be finite numbers")
    return array


def a12(x: Sequence[float] | FloatArray, y: Sequence[float] | FloatArray) -> float:
    """P(X > Y) + P(X = Y) / 2 over all pairs: 0.5 means no tendency either way, and
    ``a12(x, y) + a12(y, x) == 1``."""
    xs, ys = _sample("x", x), _sample("y", y)
    greater = int(np.count_nonzero(xs[:, None] > ys[None, :]))
    equal = int(np.count_nonzero(xs[:, None] == ys[None, :]))
    # Counting in integers keeps the two directions exact complements.
    return (2 * greater + equal) / (2 * xs.size * ys.size)


def effect_magnitude(value: float) -> str:
    """``negligible``, ``small``, ``medium`` or ``large``, symmetric about 0.5."""
    if not 0 <= value <= 1:
        raise ValueError(f"value: an A12 lies in [0, 1], got {value}")
    distance = max(value, 1 - value)
    for threshold, name in _MAGNITUDES:
        if distance >= threshold:
            return name
    return "negligible"


def mann_whitney(
    x: Sequence[float] | FloatArray, y: Sequence[float] | FloatArray
) -> tuple[float, float]:
    """The two-sided Mann-Whitney U of ``x`` (scipy's statistic for the first sample) and
    its p-value; scipy picks the exact distribution for small samples without ties."""
    xs, ys = _sample("x", x), _sample("y", y)
    result = scipy_stats.mannwhitneyu(xs, ys, alternative="two-sided")
    return float(result.statistic), float(result.pvalue)


def wilcoxon_paired(
    x: Sequence[float] | FloatArray, y: Sequence[float] | FloatArray
) -> tuple[float, float]:
    """The two-sided Wilcoxon signed-rank test of pairs ``x[i]``, ``y[i]`` (scipy's
    statistic and p-value); pairs that are all equal have nothing to rank: p = 1."""
    xs, ys = _sample("x", x), _sample("y", y)
    if xs.shape != ys.shape:
        raise ValueError(f"y: must pair x, got {ys.size} values for {xs.size}")
    if np.all(xs == ys):
        return 0.0, 1.0
    result = scipy_stats.wilcoxon(xs, ys, alternative="two-sided")
    return float(result.statistic), float(result.pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the given order: the i-th smallest of m is
    multiplied by m - i (i from 0), made monotone, capped at 1."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    adjusted = [0.0] * len(pvalues)
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (len(pvalues) - rank) * pvalues[index]))
        adjusted[index] = running
    return adjusted


@dataclass(frozen=True, slots=True, kw_only=True)
class Comparison:
    """One test: the ``metric`` of two conditions' runs at ``at`` on ``axis``."""

    first: str
    second: str
    metric: str
    axis: Axis
    at: float
    first_values: tuple[float, ...]
    second_values: tuple[float, ...]
    u: float
    p: float
    a12: float
    p_holm: float = math.nan
    """``p`` adjusted by Holm over the family (``compare_conditions``' comparisons)."""
    pairs: int = 0
    """Runs paired by seed between the two conditions (0: no paired test)."""
    w: float = math.nan
    paired_p: float = math.nan
    """The Wilcoxon signed-rank test over those pairs (NaN: none)."""
    paired_p_holm: float = math.nan

    @property
    def magnitude(self) -> str:
        return effect_magnitude(self.a12)


def _last_recorded(run: RunData, metric: str, axis: Axis) -> float:
    """Where the run's ``metric`` was last recorded on ``axis`` (NaN: never)."""
    values = run.metric(metric)
    positions = run.generation if axis == "generation" else run.evaluations
    finite = np.flatnonzero(np.isfinite(values))
    return float(positions[finite[-1]]) if finite.size else math.nan


def common_end(runs: Sequence[RunData], metric: str, axis: Axis) -> float:
    """The last generation or evaluation count that every run has ``metric`` at (NaN if
    some run has none)."""
    if not runs:
        raise ValueError("runs: need at least one run")
    if axis not in AXES:
        raise ValueError(f"axis: must be one of {', '.join(AXES)}, got {axis!r}")
    return min(_last_recorded(run, metric, axis) for run in runs)


def _by_seed(runs: Sequence[RunData], metric: str, axis: Axis, at: float) -> dict[int, float]:
    values: dict[int, float] = {}
    for run in runs:
        if axis == "generation":
            value = value_at_generation(run, metric, int(at))
        else:
            value = value_at_evaluations(run, metric, at)
        if math.isfinite(value):  # a run whose first record lies beyond ``at``
            values.setdefault(run.seed, value)
    return values


def _values(runs: Sequence[RunData], metric: str, axis: Axis, at: float) -> tuple[float, ...]:
    values = []
    for run in runs:
        if axis == "generation":
            value = value_at_generation(run, metric, int(at))
        else:
            value = value_at_evaluations(run, metric, at)
        if math.isfinite(value):  # a run whose first record lies beyond ``at``
            values.append(value)
    return tuple(values)


def compare_conditions(
    conditions: Sequence[Condition], *, metric: str, axis: Axis
) -> list[Comparison]:
    """Every pair of conditions, in their order, tested at their common end (Mann-Whitney,
    and Wilcoxon over the runs that seeds pair), p-values Holm-corrected over the pairs.
    A pair where
    one side has no value there (a run with learning has not yet reached the first
    evaluation count a run without learning recorded) is left out."""
    comparisons: list[Comparison] = []
    for first, second in itertools.combinations(conditions, 2):
        at = common_end([*first.runs, *second.runs], metric, axis)
        if not math.isfinite(at):
            continue
        xs = _values(first.runs, metric, axis, at)
        ys = _values(second.runs, metric, axis, at)
        if not xs or not ys:
            continue
        u, p = mann_whitney(xs, ys)
        first_seeds = _by_seed(first.runs, metric, axis, at)
        second_seeds = _by_seed(second.runs, metric, axis, at)
        seeds = sorted(set(first_seeds) & set(second_seeds))
        w, paired_p = math.nan, math.nan
        if seeds:
            w, paired_p = wilcoxon_paired(
                [first_seeds[seed] for seed in seeds], [second_seeds[seed] for seed in seeds]
            )
        comparisons.append(
            Comparison(
                first=first.label,
                second=second.label,
                metric=metric,
                axis=axis,
                at=at,
                first_values=xs,
                second_values=ys,
                u=u,
                p=p,
                a12=a12(xs, ys),
                pairs=len(seeds),
                w=w,
                paired_p=paired_p,
            )
        )
    return _corrected(comparisons)


def _corrected(comparisons: list[Comparison]) -> list[Comparison]:
    """The family's comparisons with Holm-adjusted p-values (paired ones over those that
    have a paired test)."""
    adjusted = holm([c.p for c in comparisons])
    paired = [i for i, c in enumerate(comparisons) if math.isfinite(c.paired_p)]
    paired_holm = holm([comparisons[i].paired_p for i in paired])
    paired_adjusted = dict(zip(paired, paired_holm, strict=True))
    return [
        replace(c, p_holm=adjusted[i], paired_p_holm=paired_adjusted.get(i, math.nan))
        for i, c in enumerate(comparisons)
    ]
