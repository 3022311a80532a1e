"""``bench api`` at toy size: real ``robofarm serve`` subprocesses answer every request of
each phase (the figures themselves are the machine's, not checked here)."""

from __future__ import annotations

import itertools

import pytest

from robofarm.bench.api import _summary, bench_api, dashboard_mix

PHASES = ("finished", "driven_elsewhere", "driven_in_process")


def test_the_quick_bench_reports_every_phase_and_no_request_failed() -> None:
    report = bench_api(quick=True, clients=4, seconds=1.0)
    assert report["quick"] is True and report["clients"] == 4 and report["robots"] == 24
    host = report["host"]
    assert isinstance(host, dict) and host["cpus"] and len(host["load_average_before"]) == 3
    for name in PHASES:
        phase = report[name]
        assert isinstance(phase, dict), name
        assert phase["errors"] == 0 and phase["failures"] == {}, (name, phase)
        assert set(phase["statuses"]) == {"200"}, (name, phase["statuses"])
        requests = phase["requests"]
        assert isinstance(requests, int) and requests > 0
        assert phase["requests_per_s"] > 0
        assert 0 < phase["p50_ms"] <= phase["p95_ms"] <= phase["p99_ms"]
        kinds = phase["by_kind"]
        assert set(kinds) == {
            "runs",
            "progress",
            "generations",
            "best",
            "studies",
            "robot",
            "samples",
            "robots_page",
        }
        assert sum(k["requests"] for k in kinds.values()) == requests
    for ratio in ("in_process_over_finished", "in_process_over_elsewhere"):
        assert isinstance(report[ratio], float) and report[ratio] > 0


def test_the_mix_alternates_runs_and_stays_in_range() -> None:
    paths = [path for _, path in itertools.islice(dashboard_mix(7, 5, live=9), 90)]
    assert any(p.startswith("/runs/9") for p in paths)
    assert not any(p.startswith("/runs/9/robots") for p in paths)  # robots of the finished run
    robots = {int(p.split("/")[4]) for p in paths if p.startswith("/runs/7/robots/")}
    assert robots <= set(range(5))


def test_quantiles_are_nearest_rank() -> None:
    summary = _summary([i / 1000 for i in range(1, 101)], 2.0)
    assert summary == {
        "requests": 100,
        "requests_per_s": 50.0,
        "p50_ms": 50.0,
        "p95_ms": 95.0,
        "p99_ms": 99.0,
    }
    with pytest.raises(ValueError, match=r"^clients:"):
        bench_api(clients=0)
