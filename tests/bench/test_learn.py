"""``robofarm bench learn``'s optimizer half: the learner's own cost, without a simulator."""

from __future__ import annotations

import pytest

from robofarm.bench.learn import bench_optimizer
from robofarm.worker.learning import LearningSettings


def small(budget: int = 6, points: int = 300) -> LearningSettings:
    """The paper's GP and acquisition with fewer random points and steps (fast)."""
    return LearningSettings(budget=budget, n_warmup=points, n_steps=points)


def test_bench_optimizer_reports_per_sample_cost() -> None:
    report = bench_optimizer(dims=3, budget=4, seed=1, settings=small(budget=4))
    assert set(report) >= {"dims", "budget", "optimizer_seconds", "optimizer_seconds_per_sample"}
    assert report["dims"] == 3.0
    assert report["budget"] == 4.0
    assert report["optimizer_seconds"] > 0.0
    assert report["optimizer_seconds_per_sample"] == pytest.approx(report["optimizer_seconds"] / 4)
    assert all(type(value) is float for value in report.values())


@pytest.mark.parametrize("dims", [0, 1.5, True])
def test_bench_optimizer_refuses_a_bad_dimension(dims: object) -> None:
    with pytest.raises(ValueError, match="dims"):
        bench_optimizer(dims=dims, budget=2)  # type: ignore[arg-type]


def test_bench_learn_reports_each_size_and_the_goal() -> None:
    """At its smallest: two sizes of a few samples, half-second `paper` trials."""
    from robofarm.bench.learn import GOAL, bench_learn

    report = bench_learn(samples=(2, 3), duration=0.5)
    runs = report["runs"]
    assert isinstance(runs, list) and [run["samples"] for run in runs] == [2, 3]
    for run in runs:
        assert run["optimizer_seconds_per_suggestion"] > 0.0
        assert run["cpu_simulation_seconds_per_sample"] > 0.0
        assert run["goal_met"] == (run["cpu_ratio_optimizer_to_simulation"] <= GOAL)
    goal = report["goal"]
    assert isinstance(goal, dict) and goal["goal"] == GOAL
    assert goal["met"] == all(run["goal_met"] for run in runs)
    assert report["preset"] == "paper" and report["duration_s"] == 0.5
