"""Helpers of the job tests: a finished tiny run to take robots from, and a job's rows in
a form two jobs can be compared by (timings, hosts and ids left out)."""

from __future__ import annotations

from typing import Any

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.runner import Coordinator
from tests.conftest import TINY


def sessions_at(url: str) -> db.SessionFactory:
    engine = db.make_engine(url)
    db.migrate(engine)
    return db.session_factory(engine)


def finished_run(sessions: db.SessionFactory, seed: int = 3, **overrides: object) -> int:
    config = build_config(preset="quick", overrides={**TINY, "seed": seed, **overrides})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=config.seed)
        session.commit()
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    return run_id


def dump_job(sessions: db.SessionFactory, job_id: int) -> dict[str, Any]:
    """Everything a job computed: its tasks' plans, results and samples."""
    with sessions() as session:
        job = db.get_job(session, job_id)
        assert job is not None
        tasks = db.job_tasks(session, job_id)
        samples = {t.idx: db.job_samples(session, job_id, t.idx) for t in tasks}
    return {
        "status": job.status,
        "config": job.config,
        "seed": job.seed,
        "tasks": [
            (
                t.idx,
                t.source_run_id,
                t.source_robot_id,
                t.genome,
                t.x0,
                t.budget,
                t.seed,
                t.fitness_before,
                t.status,
                t.fitness,
                t.learned_params,
                t.evaluations,
                t.unstable_samples,
            )
            for t in tasks
        ],
        "samples": {
            idx: [(s.idx, s.params, s.fitness, s.zeroed_by) for s in rows]
            for idx, rows in samples.items()
        },
    }
