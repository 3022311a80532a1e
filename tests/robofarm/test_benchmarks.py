"""``robofarm bench sim`` on a short run: the figures it prints are the ones it measured."""

from __future__ import annotations

from robofarm.benchmarks import bench_sim


def test_bench_sim_measures_both_presets_with_and_without_the_native_filter() -> None:
    report = bench_sim(repeats=1, duration=0.5)
    assert report["native_collision"] == "active"
    for name in ("paper", "fast"):
        row = report[name]
        assert isinstance(row, dict)
        assert row["steps"] == round(0.5 / row["timestep"])
        assert row["native_filter_same_fitness"] is True
        assert row["evaluation_seconds"] > 0
        assert row["stock_collision_evaluation_seconds"] > 0
