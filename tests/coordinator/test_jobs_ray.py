"""A job on a real local Ray farm gives the database of the same job run in-process."""

from __future__ import annotations

from pathlib import Path

import pytest

from robofarm.coordinator.dispatch import LocalDispatcher, RayDispatcher
from robofarm.coordinator.jobs import JobCoordinator
from robofarm.posthoc import PosthocRequest, create_posthoc, plan_posthoc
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
