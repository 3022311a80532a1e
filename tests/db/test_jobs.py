"""Jobs in the database: made with all their tasks, leased as runs are, results recorded
exactly once with every sample, progress counted, cancelled, deleted whole."""

from __future__ import annotations

import pytest

from robofarm import db

GENOME = '{"format": "robofarm.genome/1"}'


def _tasks(n: int, budget: int = 2) -> list[db.NewJobTask]:
    return [
        db.NewJobTask(
            idx=i,
            genome=GENOME,
            budget=budget,
            seed=100 + i,
            x0=[0.5, 0.25],
            source_run_id=1,
            source_robot_id=10 + i,
            source_generation=3,
            fitness_before=0.1 * i,
        )
        for i in range(n)
    ]


def _result(fitness: float, samples: int = 2) -> db.RobotResult:
    return db.RobotResult(
        fitness=fitness,
        learned_params=[0.5, 0.5],
        evaluations=samples,
        unstable_samples=0,
        samples=[([0.5, 0.25], fitness / 2)] + [([0.5, 0.5], fitness)] * (samples - 1),
        simulation_seconds=0.5,
        optimizer_seconds=0.1,
        wall_seconds=0.7,
        node="here",
    )


def _job(sessions: db.SessionFactory, n: int = 3) -> int:
    with sessions() as session:
        job_id = db.create_job(
            session, kind="posthoc", config={"samples": 2}, seed=7, tasks=_tasks(n), source_run_id=1
        )
        session.commit()
    return job_id


def test_job_and_tasks_read_back(sessions: db.SessionFactory) -> None:
    job_id = _job(sessions)
    with sessions() as session:
        job = db.get_job(session, job_id)
        tasks = db.job_tasks(session, job_id)
        listed = db.list_jobs(session)
    assert job is not None and job.status == "queued" and job.config == {"samples": 2}
    assert [t.idx for t in tasks] == [0, 1, 2]
    assert tasks[1].x0 == (0.5, 0.25) and tasks[1].source_robot_id == 11
    assert tasks[2].fitness_before == pytest.approx(0.2) and tasks[0].status == "pending"
    assert [j.id for j in listed] == [job_id]


def test_results_are_recorded_once_with_their_samples(sessions: db.SessionFactory) -> None:
    job_id = _job(sessions)
    with sessions() as session:
        assert db.record_job_results(session, job_id, [(0, _result(1.0)), (2, _result(3.0))]) == [
            True,
            True,
        ]
        session.commit()
    with sessions() as session:
        assert db.record_job_results(session, job_id, [(0, _result(9.0))]) == [False]
        session.commit()
    with sessions() as session:
        tasks = db.job_tasks(session, job_id)
        samples = db.job_samples(session, job_id, 0)
        progress = db.job_progress(session, [job_id])[job_id]
        pending = db.job_tasks(session, job_id, status="pending")
    assert [t.fitness for t in tasks] == [1.0, None, 3.0]
    assert [(s.idx, s.params, s.fitness) for s in samples] == [
        (0, (0.5, 0.25), 0.5),
        (1, (0.5, 0.5), 1.0),
    ]
    assert (progress.tasks, progress.done, progress.pending) == (3, 2, 1)
    assert (progress.evaluations, progress.max_evaluations) == (4, 6)
    assert [t.idx for t in pending] == [1]


def test_lease_is_held_by_one_owner_and_cancel_ends_it(sessions: db.SessionFactory) -> None:
    job_id = _job(sessions)
    with sessions() as session:
        assert db.claim_job(session, job_id, "a", 60)
        assert not db.claim_job(session, job_id, "b", 60)
        assert db.renew_job_lease(session, job_id, "a", 60)
        assert db.claimable_jobs(session) == []
        assert db.cancel_job(session, job_id) is None
        assert not db.renew_job_lease(session, job_id, "a", 60)
        assert db.cancel_job(session, job_id) == "cancelled"
        session.commit()


def test_bad_tasks_are_refused_naming_the_field(sessions: db.SessionFactory) -> None:
    with sessions() as session, pytest.raises(ValueError, match=r"tasks\[0\]\.budget"):
        bad = [db.NewJobTask(idx=0, genome=GENOME, budget=0, seed=1)]
        db.create_job(session, kind="posthoc", config={}, seed=1, tasks=bad)
    with sessions() as session, pytest.raises(ValueError, match="tasks: idx"):
        twice = [db.NewJobTask(idx=1, genome=GENOME, budget=1, seed=1)]
        db.create_job(session, kind="posthoc", config={}, seed=1, tasks=twice)
    with sessions() as session, pytest.raises(ValueError, match="kind"):
        db.create_job(session, kind="other", config={}, seed=1, tasks=_tasks(1))


def test_delete_drops_tasks_and_samples(sessions: db.SessionFactory) -> None:
    job_id = _job(sessions, n=1)
    with sessions() as session:
        db.record_job_results(session, job_id, [(0, _result(1.0))])
        assert db.delete_job(session, job_id)
        session.commit()
    with sessions() as session:
        assert db.job_tasks(session, job_id) == [] and db.job_samples(session, job_id, 0) == []
