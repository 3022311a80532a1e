"""``bench_coordinator`` at toy size: the report's shape and its arithmetic, not its speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robofarm import robot
from robofarm.bench.coordinator import (
    FARM_CPUS,
    GOAL,
    StandInDispatcher,
    bench_coordinator,
    measure_worker,
    stand_in_result,
)
from robofarm.worker.task import TaskRequest

GENOME = robot.random_genome(np.random.default_rng(0))
DIMENSION = len(robot.parameters(GENOME))


def _request(seed: int, genome: str = robot.dumps(GENOME)) -> TaskRequest:
    return TaskRequest(
        robot_id=7, genome=genome, physics="fast", duration=30.0, learning_budget=4, seed=seed
    )


def test_stand_in_results_are_realistic_and_deterministic() -> None:
    result = stand_in_result(_request(3))
    assert result == stand_in_result(_request(3))
    assert result != stand_in_result(_request(4))
    assert result.robot_id == 7 and result.evaluations == 4 and not result.failed
    assert len(result.samples) == 4
    assert DIMENSION > 0
    assert all(len(params) == DIMENSION for params, _ in result.samples)
    assert result.fitness == max(f for _, f in result.samples)
    assert result.learned_params in [params for params, _ in result.samples]
    hingeless = '{"format": "robofarm.genome/1", "core": {}}'
    assert stand_in_result(_request(3, hingeless)).samples == ()


def test_stand_in_dispatcher_times_each_dispatch() -> None:
    dispatcher = StandInDispatcher()
    results = list(dispatcher.run([_request(1), _request(2)]))
    assert [r.fitness for r in results] == [stand_in_result(_request(s)).fitness for s in (1, 2)]
    (timing,) = dispatcher.timings
    assert timing.robots == 2 and timing.samples == 8 and timing.stand_in_seconds > 0
    with pytest.raises(ValueError, match="sleep_seconds"):
        StandInDispatcher(sleep_seconds=-1.0)


def test_bench_coordinator_reports_a_ratio_per_farm_size() -> None:
    report = bench_coordinator(
        generations=2, population=10, samples=3, postgres_url=None, per_robot_seconds=2.0
    )
    assert "postgres" not in report
    sqlite = report["sqlite"]
    assert isinstance(sqlite, dict)
    own = sqlite["coordinator_seconds_per_generation"]
    assert own > 0 and sqlite["per_robot_worker_seconds"] == 2.0
    assert sqlite["goal"] == GOAL
    for cpus in FARM_CPUS:
        ratio = sqlite[f"ratio_at_{cpus}_cpus"]
        assert 0 < ratio < 1
        assert ratio == pytest.approx(own / (math.ceil(10 / cpus) * 2.0 + own), abs=1e-4)
    assert sqlite["ratio_at_2_cpus"] < sqlite["ratio_at_64_cpus"]
    assert sqlite["robots_per_generation"] == 10 and sqlite["generations_measured"] == 2
    assert sqlite["samples_per_generation"] > 0
    breakdown = sqlite["breakdown_seconds_per_generation"]
    assert 0 < breakdown["database_transactions"] < own and breakdown["transactions"] > 0
    assert len(sqlite["per_generation"]["coordinator_seconds"]) == 2
    diversity = sqlite["diversity_in_background"]
    assert diversity["seconds_per_generation"] > 0
    assert len(diversity["next_dispatch_started_before_it_finished"]) == 2
    assert all(v > 0 for v in sqlite["not_counted_seconds"].values())


def test_bench_coordinator_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="generations"):
        bench_coordinator(generations=0, postgres_url=None, per_robot_seconds=1.0)
    with pytest.raises(ValueError, match="worker_samples"):
        bench_coordinator(worker_samples=31, postgres_url=None, per_robot_seconds=1.0)
    with pytest.raises(ValueError, match="nothing to measure"):
        bench_coordinator(sqlite=False, postgres_url=None)


def test_measure_worker_scales_a_short_real_run_to_the_budget() -> None:
    worker = measure_worker(physics="fast", duration=0.5, budget=6, samples=2)
    wall, cpu, per_robot = (worker[k] for k in ("wall_seconds", "cpu_seconds", "per_robot_seconds"))
    assert isinstance(wall, float) and isinstance(cpu, float) and isinstance(per_robot, float)
    assert min(wall, cpu) > 0
    assert per_robot == pytest.approx(3 * min(wall, cpu), abs=0.01)
