"""``robofarm bench sim`` on a short run: the figures it prints are the ones it measured."""

from __future__ import annotations

from robofarm.bench.sim import bench_sim
from robofarm.worker.schedule import paper_schedule


def test_bench_sim_measures_both_presets_with_and_without_the_native_filter() -> None:
    report = bench_sim(repeats=1, duration=0.5)
    assert report["native_collision"] == "active"
    for name in ("paper", "fast"):
        row = report[name]
        assert isinstance(row, dict)
        # the paper's loop steps while time < duration: one step more when the running sum
        # of timesteps falls just short of it (fast: 400 steps of 1.25 ms sum to 0.4999...)
        assert row["steps"] == paper_schedule(row["timestep"], 0.5, 20.0).steps
        assert row["steps"] in (round(0.5 / row["timestep"]), round(0.5 / row["timestep"]) + 1)
        assert row["native_filter_same_fitness"] is True
        assert row["evaluation_seconds"] > 0
        assert row["stock_collision_evaluation_seconds"] > 0
