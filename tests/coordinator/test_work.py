"""A long-lived coordinator drives the jobs queued beside its runs (``POST /jobs``,
``robofarm posthoc --queue-only``) to the same result as ``robofarm job resume``."""

from __future__ import annotations

import pytest

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.driving import serve_runs
from robofarm.coordinator.jobs import JobCoordinator
from robofarm.coordinator.work import claimable_work
from robofarm.experiments.posthoc import PosthocRequest, create_posthoc, plan_posthoc
from tests.conftest import TINY
from tests.coordinator.job_helpers import dump_job, finished_run, sessions_at


def _queue_job(sessions: db.SessionFactory, run_id: int, seed: int) -> int:
    with sessions() as session:
        plan = plan_posthoc(session, PosthocRequest(runs=(run_id,), samples=2, seed=seed))
    return create_posthoc(sessions, plan)


@pytest.mark.parametrize("concurrent_runs", [1, 2])
def test_serving_drives_queued_runs_then_jobs(sqlite_url: str, concurrent_runs: int) -> None:
    sessions = sessions_at(sqlite_url)
    source = finished_run(sessions)
    job_id = _queue_job(sessions, source, seed=4)
    reference = _queue_job(sessions, source, seed=4)
    with sessions() as session:
        config = build_config(preset="quick", overrides={**TINY, "seed": 8})
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=8)
        session.commit()
    work = claimable_work(sessions, None)
    assert [(w.kind, w.id) for w in work] == [("run", run_id), ("job", job_id), ("job", reference)]
    assert [w.tasks for w in work] == [4, 4, 4]  # a generation's offspring; a job's tasks
    assert claimable_work(sessions, {run_id}) == work[:1]  # a study's runs only: no jobs

    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    lines: list[str] = []
    done = serve_runs(
        sessions,
        local=True,
        ray_address=None,
        poll_seconds=0.1,
        once=True,
        log=lines.append,
        concurrent_runs=concurrent_runs,
    )
    assert done == 1  # runs are counted, jobs logged
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None and run.status == "finished"
    served = dump_job(sessions, job_id)
    assert served["status"] == "finished"
    assert served == dump_job(sessions, reference)
    assert f"job {job_id}: claiming (queued, 4 of 4 tasks left)" in lines
    assert any(line.startswith(f"job {job_id}: finished, 4 tasks done") for line in lines)
    assert claimable_work(sessions, None) == []
