"""The learning-budget figure's numbers against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robofarm.analysis.budget import (
    BudgetStudy,
    budget_files,
    budget_groups,
    budget_markdown,
    relative_curve,
    samples_to_reach,
)


def test_relative_curve_is_best_so_far_over_the_maximum_padded() -> None:
    curve = relative_curve([1.0, 0.5, 2.0, 4.0, 3.0], 7)
    assert curve is not None
    # best so far 1, 1, 2, 4, 4, then padded with 4; over the maximum 4.
    assert curve.tolist() == [0.25, 0.25, 0.5, 1.0, 1.0, 1.0, 1.0]


def test_a_maximum_at_or_below_zero_is_excluded() -> None:
    assert relative_curve([0.0, 0.0], 3) is None
    assert relative_curve([-1.0, -0.5], 3) is None
    negative_start = relative_curve([-2.0, 4.0], 2)
    assert negative_start is not None and negative_start.tolist() == [-0.5, 1.0]
    with pytest.raises(ValueError, match="fitnesses"):
        relative_curve([1.0, 2.0, 3.0], 2)


def test_samples_to_reach_is_one_based_and_none_when_never() -> None:
    mean = np.array([0.2, 0.5, 0.8, 0.95])
    assert samples_to_reach(mean, 0.5) == 2
    assert samples_to_reach(mean, 0.9) == 4
    assert samples_to_reach(mean, 0.99) is None


def test_group_mean_std_and_levels_by_hand() -> None:
    groups = ["random", "random", "random", "evolved-own-first", "evolved-own-first"]
    samples = {
        0: [1.0, 2.0, 4.0],  # 0.25, 0.5, 1, 1
        1: [2.0, 2.0],  # 1, 1, 1, 1 (stopped after 2 samples)
        2: [0.0, 0.0, 0.0],  # max 0: excluded
        3: [3.0, 1.0, 6.0, 6.0],  # 0.5, 0.5, 1, 1
        # task 4 failed: absent
    }
    random, evolved = budget_groups(groups, samples, 4)
    assert (random.group, random.tasks, random.excluded) == ("random", 3, 1)
    assert random.mean.tolist() == [0.625, 0.75, 1.0, 1.0]
    assert random.std == pytest.approx([math.sqrt(2 * 0.375**2), math.sqrt(2 * 0.25**2), 0, 0])
    assert random.mean_samples_used == pytest.approx(8 / 3)
    assert (random.reach(0.5), random.reach(0.9)) == (1, 3)
    assert (evolved.tasks, evolved.excluded) == (1, 0)
    assert evolved.mean.tolist() == [0.5, 0.5, 1.0, 1.0]
    assert evolved.std.tolist() == [0.0] * 4
    assert (evolved.reach(0.5), evolved.reach(0.9)) == (1, 3)

    study = BudgetStudy(
        job_id=7, max_samples=4, patience=2, physics="fast", duration=1.0, groups=(random, evolved)
    )
    text = budget_markdown(study)
    assert "| random | 3 | 1 | 2.7 | 1 | 3 |" in text
    assert "| evolved-own-first | 1 | 0 | 4.0 | 1 | 3 |" in text
    files = budget_files(study)
    assert set(files) == {"budget.pdf", "budget.png", "budget.svg"}
    assert files == budget_files(study)  # byte-identical for the same data


def test_a_group_with_every_task_excluded_reaches_nothing() -> None:
    (only,) = budget_groups(["random"], {0: [0.0]}, 2)
    assert only.excluded == 1 and only.reach(0.5) is None
    study = BudgetStudy(
        job_id=1, max_samples=2, patience=1, physics="fast", duration=1.0, groups=(only,)
    )
    assert "| random | 1 | 1 | 1.0 | never | never |" in budget_markdown(study)
    budget_files(study)  # draws (an empty axis) without failing
