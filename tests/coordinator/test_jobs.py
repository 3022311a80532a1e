"""A job driven in-process: every task learns from its x0, the result does not depend on
the order results come back, a coordinator that dies mid-job is replaced by one that
finishes it identically, and a cancelled job stops."""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence

import pytest

from robofarm import db
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.errors import RunCancelled
from robofarm.coordinator.jobs import JobCoordinator, JobStatus
from robofarm.coordinator.seeds import job_learning_seed
from robofarm.experiments.posthoc import PosthocRequest, create_posthoc, plan_posthoc
from robofarm.worker.task import TaskRequest, TaskResult
from tests.conftest import Crash, CrashingDispatcher
from tests.coordinator.job_helpers import dump_job, finished_run, sessions_at


class ReversedDispatcher:
    """Returns results last request first, as a farm might."""

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        yield from LocalDispatcher().run(list(reversed(requests)))

    def close(self) -> None:
        return None


@pytest.fixture
def sessions(database_url: str) -> db.SessionFactory:
    return sessions_at(database_url)


def _job(sessions: db.SessionFactory, run_id: int, *, seed: int = 5, samples: int = 3) -> int:
    with sessions() as session:
        plan = plan_posthoc(session, PosthocRequest(runs=(run_id,), samples=samples, seed=seed))
    return create_posthoc(sessions, plan)


def test_job_learns_each_robot_from_its_learned_params(sessions: db.SessionFactory) -> None:
    run_id = finished_run(sessions)
    job_id = _job(sessions, run_id)
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(job_id)
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None
        population = db.population(session, run_id, run.generation)
        tasks = db.job_tasks(session, job_id)
        job = db.get_job(session, job_id)
        first = [db.job_samples(session, job_id, t.idx)[0] for t in tasks]
    assert job is not None and job.status == "finished" and job.lease_owner is None
    assert [t.source_robot_id for t in tasks] == [r.robot_id for r in population]
    assert [t.seed for t in tasks] == [job_learning_seed(5, i) for i in range(len(tasks))]
    for task, robot, sample in zip(tasks, population, first, strict=True):
        assert task.status == "done" and task.evaluations == 3
        assert task.x0 == robot.learned_params
        # The first sample is the robot's learned controller, under its run's physics.
        assert sample.params == robot.learned_params and sample.fitness == robot.fitness
        assert task.fitness is not None and robot.fitness is not None
        assert task.fitness >= robot.fitness == task.fitness_before


def test_same_seed_same_job_whatever_the_order(sessions: db.SessionFactory) -> None:
    run_id = finished_run(sessions)
    one, two, other = _job(sessions, run_id), _job(sessions, run_id), _job(sessions, run_id, seed=6)
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(one)
    JobCoordinator(sessions=sessions, dispatcher=ReversedDispatcher()).run(two)
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(other)
    assert dump_job(sessions, one) == dump_job(sessions, two)
    assert dump_job(sessions, one)["samples"] != dump_job(sessions, other)["samples"]


def test_a_crashed_job_resumes_to_the_same_result(sessions: db.SessionFactory) -> None:
    run_id = finished_run(sessions)
    reference, job_id = _job(sessions, run_id), _job(sessions, run_id)
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    with pytest.raises(Crash):
        JobCoordinator(sessions=sessions, dispatcher=CrashingDispatcher(after=2)).run(job_id)
    with sessions() as session:
        assert db.job_progress(session, [job_id])[job_id].done == 2
    # The crash released the lease on its way out (a SIGKILL does not: tests/cli).
    seen: list[JobStatus] = []
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher(), progress=seen.append).run(
        job_id
    )
    # The resumed coordinator's progress counts what was recorded before it, then the rest.
    assert [(p.tasks_done, p.evaluations) for p in seen] == [(2, 6), (3, 9), (4, 12)]
    assert {(p.tasks_total, p.max_evaluations) for p in seen} == {(4, 12)}
    assert dump_job(sessions, job_id) == dump_job(sessions, reference)


class CancellingDispatcher:
    """Cancels the job through the database after the first result, as the API would."""

    def __init__(self, sessions: db.SessionFactory, job_id: int) -> None:
        self._sessions, self._job_id = sessions, job_id

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for n, result in enumerate(LocalDispatcher().run(requests)):
            if n == 1:
                with self._sessions() as session:
                    db.cancel_job(session, self._job_id)
                    session.commit()
                assert stop is not None and stop.wait(10)  # the heartbeat notices
            yield result

    def close(self) -> None:
        return None


def test_a_cancelled_job_stops(sessions: db.SessionFactory) -> None:
    job_id = _job(sessions, finished_run(sessions))
    coordinator = JobCoordinator(
        sessions=sessions,
        dispatcher=CancellingDispatcher(sessions, job_id),
        lease_ttl=0.6,
    )
    with pytest.raises(RunCancelled):
        coordinator.run(job_id)
    with sessions() as session:
        job = db.get_job(session, job_id)
        progress = db.job_progress(session, [job_id])[job_id]
    assert job is not None and job.status == "cancelled"
    assert progress.pending > 0
