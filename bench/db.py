"""How long the coordinator's per-generation writes take (the write paths of ``robofarm.db``),
to check they stay a small fraction (goal: <= 1 %) of a generation's wall time.

``bench_writes`` mimics one generation of the paper's setup on a real database: add 200
pending robots, record 200 results of 30 samples each (one transaction per result, as the
coordinator commits them as they arrive), write the generation. For comparison it also
records a second generation's results in a single transaction (``record_results``), the
floor when results arrive in bursts. It works in runs of its own and deletes them
afterwards, so it may be pointed at a live database.
"""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import URL

from robofarm.db.engine import make_engine
from robofarm.db.generations import write_generation
from robofarm.db.migration import migrate
from robofarm.db.robots import add_robots, record_result, record_results
from robofarm.db.rows import GenerationStats, NewRobot, RobotResult
from robofarm.db.runs import create_run, delete_run
from robofarm.db.sessions import SessionFactory, session_factory

__all__ = ["bench_writes"]


def _genome(robot_id: int) -> str:
    """A genome-sized JSON text (about 2 KB, like a 20-module robot)."""
    modules = [
        {"type": "hinge", "slot": i % 4, "rotation": 90 * (i % 2), "phase": 0.1 * i}
        for i in range(20)
    ]
    return json.dumps({"id": robot_id, "core": {"children": modules}})


def _result(i: int, samples: int, params: int) -> RobotResult:
    return RobotResult(
        fitness=0.01 * i,
        learned_params=[0.5] * params,
        evaluations=samples,
        unstable_samples=0,
        samples=[([0.001 * k] * params, 0.0001 * k) for k in range(samples)],
        simulation_seconds=1.0,
        optimizer_seconds=0.1,
        wall_seconds=1.2,
        node="bench",
    )


def _new_run(sessions: SessionFactory) -> int:
    with sessions() as session:
        run_id = create_run(session, config={"benchmark": "bench_writes"}, seed=0)
        session.commit()
    return run_id


def bench_writes(
    url: str | URL | None = None,
    *,
    robots: int = 200,
    samples: int = 30,
    params: int = 12,
) -> dict[str, Any]:
    """Seconds taken by each write path for one generation; see the module docstring."""
    for name, value in (("robots", robots), ("samples", samples), ("params", params)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
    engine = make_engine(url)
    run_ids: list[int] = []
    news = [NewRobot(i, None, 0, _genome(i)) for i in range(robots)]
    results = [_result(i, samples, params) for i in range(robots)]
    try:
        migrate(engine)
        sessions = session_factory(engine)
        run_ids.append(_new_run(sessions))
        run_id = run_ids[0]
        started = time.perf_counter()
        with sessions() as session:
            add_robots(session, run_id, news)
            session.commit()
        added = time.perf_counter()
        for i, result in enumerate(results):
            with sessions() as session:
                record_result(session, run_id, i, result)
                session.commit()
        recorded = time.perf_counter()
        members = [(i, rank) for rank, i in enumerate(reversed(range(robots)))]
        stats = GenerationStats(
            best=0.01 * (robots - 1), mean=1.0, std=0.5, best_so_far=2.0, wall_seconds=60.0
        )
        with sessions() as session:
            write_generation(session, run_id, 0, members, stats, robots * samples)
            session.commit()
        written = time.perf_counter()

        run_ids.append(_new_run(sessions))
        with sessions() as session:
            add_robots(session, run_ids[1], news)
            session.commit()
        batch_started = time.perf_counter()
        with sessions() as session:
            record_results(session, run_ids[1], list(enumerate(results)))
            session.commit()
        batch_done = time.perf_counter()
    finally:
        with session_factory(engine)() as session:
            for run_id in run_ids:
                delete_run(session, run_id)
            session.commit()
        engine.dispose()
    return {
        "dialect": engine.dialect.name,
        "robots": robots,
        "samples": robots * samples,
        "add_robots_s": round(added - started, 4),
        "record_results_s": round(recorded - added, 4),
        "per_result_ms": round(1000 * (recorded - added) / robots, 3),
        "write_generation_s": round(written - recorded, 4),
        "total_s": round(written - started, 4),
        "record_results_one_transaction_s": round(batch_done - batch_started, 4),
    }
