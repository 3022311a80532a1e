"""``robofarm bench diversity`` at toy size: the report's figures, not its speed."""

from __future__ import annotations

import pytest

from robofarm.bench.diversity import bench_diversity, bench_paper_diversity


def test_bench_diversity_small() -> None:
    result = bench_diversity(population=25, nodes=8, seed=1)
    assert result["population"] == 25
    assert result["pairs"] == 25 * 24 / 2
    assert result["seconds_fast"] > 0
    assert result["seconds_zss_sample_extrapolated"] > 0
    assert set(result) >= {"population", "pairs", "seconds_fast", "seconds_zss_sample_extrapolated"}


def test_bench_paper_diversity_small() -> None:
    result = bench_paper_diversity(population=12, seed=3)
    assert result["pairs"] == 66
    assert result["seconds_paper"] > 0
    assert result["mean_paper_distance"] > 0
    ratio = result["mean_paper_distance"] / result["mean_zss_distance"]
    assert result["paper_over_zss"] == pytest.approx(ratio)
