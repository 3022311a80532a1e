"""The farm benchmark's accounting: barrier idle, list scheduling, projections."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm.bench.farm import barrier_idle, bench_farm, project, simulate_generation

durations = st.lists(st.floats(0.01, 100.0), min_size=1, max_size=60)


def test_barrier_idle_counts_the_cpus_freed_by_the_last_results() -> None:
    # Two CPUs; the last two results arrive at 9 s and 10 s: one CPU waits 1 s.
    assert barrier_idle([1.0, 2.0, 5.0, 9.0, 10.0], wall=10.0, workers=2) == pytest.approx(1.0)
    # One CPU never waits at the barrier.
    assert barrier_idle([1.0, 2.0, 3.0], wall=3.0, workers=1) == 0.0
    # More CPUs than tasks: every result's CPU waits until the last one.
    assert barrier_idle([1.0, 3.0], wall=3.0, workers=8) == pytest.approx(2.0)


@given(durations, st.integers(1, 64))
def test_a_generation_lasts_between_its_longest_task_and_all_tasks_in_a_row(
    tasks: list[float], workers: int
) -> None:
    wall = simulate_generation(tasks, workers, round_trip=0.0)
    assert max(tasks) - 1e-9 <= wall <= sum(tasks) + 1e-9
    assert sum(tasks) / workers - 1e-9 <= wall <= sum(tasks) / workers + max(tasks) + 1e-9
    if workers == 1:
        assert wall == pytest.approx(sum(tasks))


@given(durations, st.integers(1, 8), st.floats(0.0, 1.0))
def test_each_task_costs_its_cpu_one_round_trip(
    tasks: list[float], workers: int, round_trip: float
) -> None:
    # Graham's bounds for list scheduling, with each task lengthened by its round trip.
    wall = simulate_generation(tasks, workers, round_trip)
    work = sum(tasks) + round_trip * len(tasks)
    assert work / workers - 1e-9 <= wall <= work / workers + max(tasks) + round_trip + 1e-9


def test_projection_efficiency_falls_with_cpus_and_recovers_with_concurrent_runs() -> None:
    tasks = [1.0, 2.0, 3.0, 0.5, 1.5] * 20
    one = project(task_seconds=tasks, round_trip=0.0, workers=2, tasks_per_generation=200)
    many = project(task_seconds=tasks, round_trip=0.0, workers=256, tasks_per_generation=200)
    shared = project(
        task_seconds=tasks, round_trip=0.0, workers=256, tasks_per_generation=200,
        concurrent_runs=16,
    )  # fmt: skip
    assert 0.97 < one <= 1.0
    assert many < 200 / 256  # more CPUs than tasks: some never work
    assert many < shared < 1.0


def test_longest_first_shortens_the_tail_as_far_as_its_predictions_rank_the_tasks() -> None:
    rng = np.random.default_rng(1)
    tasks = rng.lognormal(0.0, 0.5, size=400).tolist()
    noise = rng.lognormal(0.0, 0.3, size=400)
    kwargs = {"task_seconds": tasks, "round_trip": 0.0, "workers": 64, "tasks_per_generation": 200}
    bred = project(**kwargs, order="as-bred")
    perfect = project(**kwargs, order="longest-first", predicted=tasks)
    rough = project(**kwargs, order="longest-first", predicted=(np.array(tasks) * noise).tolist())
    reversed_ = project(**kwargs, order="longest-first", predicted=[-t for t in tasks])
    assert reversed_ < bred < rough < perfect <= 1.0
    with pytest.raises(ValueError, match="predicted"):
        project(**kwargs, order="longest-first", predicted=tasks[:3])


@pytest.mark.ray
@pytest.mark.slow
def test_bench_farm_runs_the_same_work_on_one_and_two_cpus() -> None:
    report = bench_farm(quick=True, seed=0)
    generations = report["generations"]
    assert isinstance(generations, dict)
    one, two = generations["1"], generations["2"]
    assert [g["evaluations"] for g in one] == [g["evaluations"] for g in two]
    for g in one + two:
        shares = g["busy_share"] + g["barrier_idle_share"] + g["round_trip_idle_share"]
        assert shares == pytest.approx(1.0, abs=0.02)
    assert all(g["barrier_idle_share"] == 0.0 for g in one)
    pair = report["two_runs_at_once_on_2_cpus"]
    assert isinstance(pair, dict) and 0.0 < pair["busy_share"] <= 1.0
    efficiency = report["efficiency"]
    assert isinstance(efficiency, float) and 0.0 < efficiency <= 1.2
    projection = report["projection"]
    assert isinstance(projection, dict)
    goal = projection["goal_one_run_64_cpus"]
    assert 0.0 < goal["before"] <= 1.0 and 0.0 < goal["after"] <= 1.0
    assert goal["met"] == (goal["after"] >= 0.9)
    # The goal is judged with guesses: the lower of the two selections' replayed shares.
    guesses = projection["one_run_with_guesses"]
    assert set(guesses) == {"elitist", "generational"}
    with_guesses = [guesses[s]["64_cpus"]["with_guesses"] for s in guesses]
    assert goal["after"] == min(with_guesses)
    for selection in guesses.values():
        for farm in ("64_cpus", "256_cpus"):
            share = selection[farm]
            assert 0.0 < share["longest_first"] <= 1.0 and 0.0 < share["with_guesses"] <= 1.0
            assert share["right_share"] is None or 0.0 <= share["right_share"] <= 1.0
    real = report["guesses_on_2_cpus"]
    assert isinstance(real, dict)
    assert real["guesses_adopted"] + real["guesses_discarded"] <= real["guesses_started"]
    shares = projection["efficiency"]["learning_30"]
    assert set(shares) == {"before", "after"}
    assert "64_cpus_auto_2_runs" in shares["after"] and "256_cpus_auto_8_runs" in shares["after"]
