"""The write-path benchmark runs, cleans up after itself, and reports every phase."""

from __future__ import annotations

from robofarm import db
from robofarm.bench.db import bench_writes


def test_bench_writes(db_url: str) -> None:
    report = bench_writes(db_url, robots=20, samples=5)
    assert report["robots"] == 20 and report["samples"] == 100
    for key in ("add_robots_s", "record_results_s", "write_generation_s", "total_s"):
        assert report[key] >= 0
    engine = db.make_engine(db_url)
    with db.session_factory(engine)() as session:
        assert db.list_runs(session) == []
    engine.dispose()
