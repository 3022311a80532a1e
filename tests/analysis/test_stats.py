"""Means and intervals over runs, per generation and on a common evaluation grid."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as scipy_stats

from robofarm.analysis import (
    evaluation_grid,
    group_conditions,
    interpolate,
    load_dataset,
    mean_ci,
    over_evaluations,
    over_generations,
)
from tests.analysis.conftest import stats_of

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


def test_per_generation_means_are_those_of_the_db_rows(study_url: str) -> None:
    rows = stats_of(study_url)
    for condition in group_conditions(load_dataset(study_url).runs):
        for metric in ("best_so_far", "best", "mean", "diversity", "diversity_paper"):
            band = over_generations(condition, metric)
            assert band.x.tolist() == [0, 1, 2] and band.n.tolist() == [2, 2, 2]
            for g in range(3):
                values = [getattr(rows[i][g], metric) for i in condition.run_ids]
                assert band.mean[g] == statistics.fmean(values)
                assert band.std[g] == pytest.approx(statistics.stdev(values), rel=1e-12)
                mean, scale = statistics.fmean(values), statistics.stdev(values)
                low, high = (
                    (mean, mean)
                    if scale == 0
                    else scipy_stats.t.interval(
                        0.95, len(values) - 1, loc=mean, scale=scale / math.sqrt(len(values))
                    )
                )
                assert (band.low[g], band.high[g]) == pytest.approx((low, high), rel=1e-9)


def test_a_run_in_progress_counts_where_it_has_generations(unfinished_url: str) -> None:
    first = group_conditions(load_dataset(unfinished_url).runs)[0]
    assert first.run_ids == (1, 2, 5)
    band = over_generations(first, "best_so_far")
    assert band.n.tolist() == [3, 3, 2]


def test_the_evaluation_grid_is_exact_at_every_recorded_point(study_url: str) -> None:
    runs = load_dataset(study_url).runs
    grid = evaluation_grid(runs)
    assert grid.tolist() == [4, 8, 12, 16, 24]  # learning 1: 4 a generation, learning 2: 8
    for run in runs:
        on_grid = interpolate(run.evaluations, run.best_so_far, grid)
        recorded = np.searchsorted(grid, run.evaluations)
        assert on_grid[recorded].tolist() == run.best_so_far.tolist()
        outside = (grid < run.evaluations[0]) | (grid > run.evaluations[-1])
        assert np.isnan(on_grid[outside]).all() and np.isfinite(on_grid[~outside]).all()
    first, second = group_conditions(runs)
    band = over_evaluations(second, "best_so_far", grid=grid)
    assert band.x.tolist() == [8, 12, 16, 24]
    rows = stats_of(study_url)
    assert band.mean[0] == statistics.fmean(rows[i][0].best_so_far for i in second.run_ids)
    assert band.mean[1] == statistics.fmean(  # halfway between generations 0 and 1
        (rows[i][0].best_so_far + rows[i][1].best_so_far) / 2 for i in second.run_ids
    )
    assert over_evaluations(first, "best_so_far", grid=grid).x.tolist() == [4, 8, 12]


@given(
    st.lists(st.tuples(finite, finite), min_size=1, max_size=20, unique_by=lambda p: p[0]),
    st.lists(finite, max_size=30),
)
def test_interpolation_is_exact_at_records_and_bounded_between(
    points: list[tuple[float, float]], queries: list[float]
) -> None:
    points.sort()
    x = [p[0] for p in points]
    y = [p[1] for p in points]
    assert interpolate(x, y, x).tolist() == y
    out = interpolate(x, y, queries)
    for query, value in zip(queries, out, strict=True):
        if x[0] <= query <= x[-1]:
            index = int(np.searchsorted(x, query))
            neighbours = [y[index]] if x[index] == query else [y[index - 1], y[index]]
            assert min(neighbours) - 1e-6 <= value <= max(neighbours) + 1e-6
        else:
            assert math.isnan(value)


@given(
    st.lists(st.floats(min_value=0, max_value=100), min_size=2, max_size=20),
    st.lists(st.floats(min_value=0, max_value=1000), min_size=2, max_size=30),
)
def test_interpolating_a_rising_curve_gives_a_rising_curve(
    steps: list[float], queries: list[float]
) -> None:
    x = np.arange(len(steps), dtype=float) * 50
    y = np.cumsum(steps)
    out = interpolate(x, y, sorted(queries))
    inside = out[np.isfinite(out)]
    assert (np.diff(inside) >= 0).all()
    assert ((inside >= y[0]) & (inside <= y[-1])).all()


def test_interpolation_skips_missing_values_and_refuses_bad_x() -> None:
    assert interpolate([0, 1, 2], [0.0, math.nan, 2.0], [1.0]).tolist() == [1.0]
    with pytest.raises(ValueError, match=r"^x: must increase strictly$"):
        interpolate([0, 0], [1, 2], [0])
    with pytest.raises(ValueError, match=r"^y: must have as many values as x"):
        interpolate([0, 1], [1], [0])


@given(st.lists(finite, min_size=2, max_size=30))
def test_the_interval_is_students_t_around_the_mean(values: list[float]) -> None:
    estimate = mean_ci(values)
    assert estimate.low <= estimate.mean <= estimate.high
    assert estimate.n == len(values)
    assert estimate.mean == statistics.fmean(values)


def test_a_single_run_has_no_interval() -> None:
    estimate = mean_ci([2.5, math.nan])
    assert (estimate.mean, estimate.n) == (2.5, 1)
    assert math.isnan(estimate.low) and math.isnan(estimate.high)
    with pytest.raises(ValueError, match=r"^values: no finite value"):
        mean_ci([math.nan])
