"""A job on a real local Ray farm gives the database of the same job run in-process."""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from sqlalchemy import update

from robofarm import db
from robofarm.coordinator.dispatch import LocalDispatcher, RayDispatcher
from robofarm.coordinator.errors import CoordinatorStopped
from robofarm.coordinator.jobs import JobCoordinator
from robofarm.db.models import Job
from robofarm.experiments.posthoc import PosthocRequest, create_posthoc, plan_posthoc
from robofarm.worker.stack import current
from tests.coordinator.job_helpers import dump_job, finished_run, sessions_at

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def test_a_job_on_ray_equals_one_in_process(tmp_path: Path) -> None:
    sessions = sessions_at(f"sqlite:///{tmp_path / 'jobs.sqlite'}")
    run_id = finished_run(sessions)
    ids = []
    for _ in range(2):
        with sessions() as session:
            plan = plan_posthoc(session, PosthocRequest(runs=(run_id,), samples=3, seed=2))
        ids.append(create_posthoc(sessions, plan))
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(ids[0])
    dispatcher = RayDispatcher(num_cpus=2)
    try:
        JobCoordinator(sessions=sessions, dispatcher=dispatcher).run(ids[1])
    finally:
        dispatcher.close()
    assert dump_job(sessions, ids[1]) == dump_job(sessions, ids[0])


def test_a_job_of_other_physics_waits_says_why_and_records_nothing(tmp_path: Path) -> None:
    """No node of this farm has the job's physics (its stack says MuJoCo 4.2.0): nothing is
    sent, the job's waiting note names what differs, and a stop leaves every task pending."""
    sessions = sessions_at(f"sqlite:///{tmp_path / 'jobs.sqlite'}")
    run_id = finished_run(sessions)
    with sessions() as session:
        plan = plan_posthoc(session, PosthocRequest(runs=(run_id,), samples=3, seed=2))
    job_id = create_posthoc(sessions, plan)
    here = current(native_filter=False)
    other = replace(
        here, packages=tuple((n, "4.2.0" if n == "mujoco" else v) for n, v in here.packages)
    )
    with sessions() as session:
        job = db.get_job(session, job_id)
        assert job is not None and job.fingerprint == here.fingerprint  # recorded at creation
        values = {"stack": other.as_dict(), "fingerprint": other.fingerprint}
        session.execute(update(Job).where(Job.id == job_id).values(**values))
        session.commit()
    stop = threading.Event()
    dispatcher = RayDispatcher(num_cpus=1)
    errors: list[BaseException] = []

    def drive() -> None:
        try:
            JobCoordinator(sessions=sessions, dispatcher=dispatcher, stop=stop).run(job_id)
        except CoordinatorStopped as error:
            errors.append(error)

    thread = threading.Thread(target=drive)
    thread.start()
    try:
        deadline = time.monotonic() + 60
        waiting = None
        while waiting is None and time.monotonic() < deadline:
            time.sleep(0.2)
            with sessions() as session:
                job = db.get_job(session, job_id)
                waiting = None if job is None else job.waiting
        assert waiting is not None, "the job never said why it waits"
        assert f"mujoco 4.2.0 -> {dict(here.packages)['mujoco']}" in waiting
    finally:
        stop.set()
        thread.join(timeout=60)
        dispatcher.close()
    assert errors and not thread.is_alive()
    with sessions() as session:
        assert {t.status for t in db.job_tasks(session, job_id)} == {"pending"}
