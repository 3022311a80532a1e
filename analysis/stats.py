"""Curves over repetitions: a condition's mean and 95 % confidence interval per generation
and per function-evaluation count.

Two axes because the paper's question depends on the axis: over generations learning wins
clearly, over function evaluations (what a simulation pays for) much less. Runs with
learning 30 spend 30 times the evaluations per generation, so at one evaluation count the
conditions stand at different generations; their curves are interpolated onto one grid of
evaluation counts, the union of every run's recorded counts, so each run is exact where it
has a record and conditions can be compared at the same budget.

Means are exactly rounded (``math.fsum``), so they do not depend on the order runs are
read in; intervals are Student-t over runs (the runs are few, 12 in the paper, and their
end values roughly normal), which needs no random resampling and so keeps a report the same
byte for byte.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from scipy import stats as scipy_stats

from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import METRICS, FloatArray, RunData

__all__ = [
    "CONFIDENCE",
    "Band",
    "Estimate",
    "evaluation_grid",
    "interpolate",
    "mean_ci",
    "over_evaluations",
    "over_generations",
    "value_at_evaluations",
    "value_at_generation",
]

CONFIDENCE: Final = 0.95


@dataclass(frozen=True, slots=True, kw_only=True)
class Estimate:
    """The mean of ``n`` values with its sample standard deviation and confidence
    interval; ``std``, ``low`` and ``high`` are NaN for a single value (no spread known)."""

    mean: float
    std: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2


@functools.cache
def _t_quantile(dof: int, confidence: float) -> float:
    return float(scipy_stats.t.ppf(0.5 + confidence / 2, dof))


def mean_ci(values: Sequence[float] | FloatArray, *, confidence: float = CONFIDENCE) -> Estimate:
    """Mean and two-sided Student-t interval of the finite ``values`` (NaN: not recorded)."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence: must lie in (0, 1), got {confidence}")
    finite = [float(v) for v in values if math.isfinite(v)]
    n = len(finite)
    if n == 0:
        raise ValueError("values: no finite value to average")
    mean = math.fsum(finite) / n
    if n == 1:
        return Estimate(mean=mean, std=math.nan, low=math.nan, high=math.nan, n=1)
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in finite) / (n - 1))
    half = _t_quantile(n - 1, confidence) * std / math.sqrt(n)
    return Estimate(mean=mean, std=std, low=mean - half, high=mean + half, n=n)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Band:
    """A condition's curve of one metric: at each ``x`` the mean over the ``n`` runs that
    have a value there, their standard deviation and the confidence interval."""

    label: str
    metric: str
    x: FloatArray
    mean: FloatArray
    std: FloatArray
    low: FloatArray
    high: FloatArray
    n: npt.NDArray[np.int64]

    def until(self, limit: float) -> Band:
        """The part of the curve at ``x <= limit``."""
        keep = self.x <= limit
        return Band(
            label=self.label,
            metric=self.metric,
            x=self.x[keep],
            mean=self.mean[keep],
            std=self.std[keep],
            low=self.low[keep],
            high=self.high[keep],
            n=self.n[keep],
        )


def _band(label: str, metric: str, x: FloatArray, matrix: FloatArray) -> Band:
    """Per column of ``matrix`` (runs x points, NaN where a run has no value), keeping
    only the columns some run has a value in."""
    estimates: list[tuple[float, Estimate]] = []
    for index, position in enumerate(x):
        column = matrix[:, index]
        if np.isfinite(column).any():
            estimates.append((float(position), mean_ci(column)))
    return Band(
        label=label,
        metric=metric,
        x=np.array([p for p, _ in estimates], dtype=np.float64),
        mean=np.array([e.mean for _, e in estimates], dtype=np.float64),
        std=np.array([e.std for _, e in estimates], dtype=np.float64),
        low=np.array([e.low for _, e in estimates], dtype=np.float64),
        high=np.array([e.high for _, e in estimates], dtype=np.float64),
        n=np.array([e.n for _, e in estimates], dtype=np.int64),
    )


def _check_metric(metric: str) -> None:
    if metric not in METRICS:
        raise ValueError(f"metric: must be one of {', '.join(METRICS)}, got {metric!r}")


def over_generations(condition: Condition, metric: str) -> Band:
    """The condition's curve over generations; a run still in progress counts where it has
    generations, so ``n`` falls where it stops."""
    _check_metric(metric)
    last = max(run.last_generation for run in condition.runs)
    x = np.arange(last + 1, dtype=np.float64)
    matrix = np.full((len(condition.runs), last + 1), np.nan)
    for row, run in enumerate(condition.runs):
        matrix[row, run.generation] = run.metric(metric)
    return _band(condition.label, metric, x, matrix)


def _as_1d(name: str, values: Sequence[float] | FloatArray) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f"{name}: must be one-dimensional, got shape {array.shape}")
    return array


def interpolate(
    x: Sequence[float] | FloatArray,
    y: Sequence[float] | FloatArray,
    grid: Sequence[float] | FloatArray,
) -> FloatArray:
    """``y`` at each ``grid`` point, linear between recorded points and exactly ``y`` at
    them; NaN outside the recorded range (a run says nothing about budgets it never
    reached) and NaN values of ``y`` (not recorded) are skipped over."""
    xs, ys, at = _as_1d("x", x), _as_1d("y", y), _as_1d("grid", grid)
    if xs.shape != ys.shape:
        raise ValueError(f"y: must have as many values as x ({xs.size}), got {ys.size}")
    if not np.isfinite(xs).all():
        raise ValueError("x: must be finite")
    if xs.size > 1 and not (np.diff(xs) > 0).all():
        raise ValueError("x: must increase strictly")
    keep = np.isfinite(ys)
    xs, ys = xs[keep], ys[keep]
    out = np.full(at.shape, np.nan)
    if xs.size == 0:
        return out
    inside = (at >= xs[0]) & (at <= xs[-1])
    if xs.size == 1:
        out[inside] = ys[0]
        return out
    # From the fraction of the way between the neighbours, not np.interp's slope, which
    # overflows to inf between points closer than y's range over the float maximum (found by
    # hypothesis); clamped to the neighbours, so rounding never leaves them or breaks a rise.
    query = at[inside]
    upper = np.clip(np.searchsorted(xs, query, side="right"), 1, xs.size - 1)
    lower = upper - 1
    weight = (query - xs[lower]) / (xs[upper] - xs[lower])
    low, high = ys[lower], ys[upper]
    value = np.clip(low + (high - low) * weight, np.minimum(low, high), np.maximum(low, high))
    out[inside] = np.where(weight == 1.0, high, value)
    return out


def evaluation_grid(runs: Sequence[RunData]) -> FloatArray:
    """Every evaluation count any of ``runs`` recorded, ascending: on this grid each run
    is exact at its own records and every condition can be read at every count."""
    if not runs:
        raise ValueError("runs: need at least one run")
    grid: FloatArray = np.unique(np.concatenate([run.evaluations for run in runs]))
    return grid


def over_evaluations(
    condition: Condition, metric: str, *, grid: Sequence[float] | FloatArray | None = None
) -> Band:
    """The condition's curve over function evaluations, each run interpolated onto
    ``grid`` (default: the condition's own recorded counts); points no run reaches are
    left out."""
    _check_metric(metric)
    at = evaluation_grid(condition.runs) if grid is None else _as_1d("grid", grid)
    matrix = np.vstack(
        [interpolate(run.evaluations, run.metric(metric), at) for run in condition.runs]
    )
    return _band(condition.label, metric, at, matrix)


def value_at_generation(run: RunData, metric: str, generation: int) -> float:
    """The run's value at ``generation``; NaN if it has no such generation or no value."""
    _check_metric(metric)
    index = np.flatnonzero(run.generation == generation)
    return float(run.metric(metric)[index[0]]) if index.size else math.nan


def value_at_evaluations(run: RunData, metric: str, evaluations: float) -> float:
    """The run's value interpolated at ``evaluations``; NaN outside its recorded range."""
    _check_metric(metric)
    return float(interpolate(run.evaluations, run.metric(metric), [evaluations])[0])
