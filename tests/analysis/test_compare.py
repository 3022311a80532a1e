"""Mann-Whitney U and Vargha-Delaney A12 between conditions at their common end."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats as scipy_stats

from robofarm.analysis import (
    a12,
    compare_conditions,
    effect_magnitude,
    group_conditions,
    load_dataset,
    mann_whitney,
    value_at_evaluations,
)
from tests.analysis.conftest import LABELS, stats_of

samples = st.lists(st.integers(min_value=-5, max_value=5).map(float), min_size=1, max_size=15)


def test_p_values_are_scipys_on_the_db_values(study_url: str) -> None:
    rows = stats_of(study_url)
    conditions = group_conditions(load_dataset(study_url).runs)
    (comparison,) = compare_conditions(conditions, metric="best_so_far", axis="generation")
    assert (comparison.first, comparison.second, comparison.at) == (*LABELS, 2)
    xs = [rows[i][2].best_so_far for i in (1, 2)]
    ys = [rows[i][2].best_so_far for i in (3, 4)]
    assert comparison.first_values == tuple(xs) and comparison.second_values == tuple(ys)
    expected = scipy_stats.mannwhitneyu(xs, ys, alternative="two-sided")
    assert (comparison.u, comparison.p) == (expected.statistic, expected.pvalue)
    assert comparison.a12 == a12(xs, ys)


def test_over_evaluations_both_are_read_at_the_largest_common_count(study_url: str) -> None:
    conditions = group_conditions(load_dataset(study_url).runs)
    (comparison,) = compare_conditions(conditions, metric="diversity", axis="evaluations")
    assert comparison.at == 12  # learning 1 ends at 12 evaluations, learning 2 at 24
    second = conditions[1].runs
    assert comparison.second_values == tuple(
        value_at_evaluations(run, "diversity", 12) for run in second
    )


def test_a_run_in_progress_moves_the_common_end(unfinished_url: str) -> None:
    conditions = group_conditions(load_dataset(unfinished_url).runs)
    (comparison,) = compare_conditions(conditions, metric="best_so_far", axis="generation")
    assert comparison.at == 1 and len(comparison.first_values) == 3


def test_a12_of_identical_samples_is_a_half() -> None:
    assert a12([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.5
    assert a12([4.0], [4.0]) == 0.5
    assert a12([2.0, 3.0], [0.0, 1.0]) == 1.0
    assert effect_magnitude(0.5) == "negligible" and effect_magnitude(0.0) == "large"
    assert effect_magnitude(0.6) == "small" and effect_magnitude(0.35) == "medium"


@given(samples, samples)
def test_a12_is_antisymmetric_and_is_scipys_u_over_mn(x: list[float], y: list[float]) -> None:
    assert a12(x, y) + a12(y, x) == 1
    u, p = mann_whitney(x, y)
    assert a12(x, y) == pytest.approx(u / (len(x) * len(y)), abs=1e-12)
    expected = scipy_stats.mannwhitneyu(x, y, alternative="two-sided")
    assert (u, p) == (expected.statistic, expected.pvalue)
    assert 0 <= p <= 1


def test_bad_samples_name_the_argument() -> None:
    with pytest.raises(ValueError, match=r"^x: must be a non-empty list of numbers$"):
        a12([], [1.0])
    with pytest.raises(ValueError, match=r"^y: must be finite numbers$"):
        mann_whitney([1.0], [float("nan")])
