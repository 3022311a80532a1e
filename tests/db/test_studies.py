"""Studies in the database: a study and its runs in one transaction, read back, cancelled."""

from __future__ import annotations

import pytest

from robofarm import db


def _runs(count: int, *, bad_at: int | None = None) -> list[db.NewStudyRun]:
    return [
        db.NewStudyRun(
            config={"seed": seed},
            seed=seed,
            # a condition longer than its column is refused by create_run
            condition="x" * 201 if seed == bad_at else f"learning_budget={1 + seed % 2}",
        )
        for seed in range(count)
    ]


def test_create_study_writes_the_study_and_its_runs(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        study_id, run_ids = db.create_study(
            session, name="tiny", design={"factors": {"learning_budget": [1, 2]}}, runs=_runs(4)
        )
        session.commit()
    with sessions() as session:
        study = db.get_study(session, study_id)
        runs = db.list_runs(session, study_id=study_id)
        assert [s.id for s in db.list_studies(session)] == [study_id]
    assert study is not None and study.name == "tiny"
    assert study.design == {"factors": {"learning_budget": [1, 2]}}
    assert [run.id for run in runs] == run_ids
    assert [(run.seed, run.condition, run.study_id) for run in runs[:2]] == [
        (0, "learning_budget=1", study_id),
        (1, "learning_budget=2", study_id),
    ]
    assert runs[0].name == "tiny seed 0"
    assert all(run.status == "queued" for run in runs)


def test_create_study_is_all_or_nothing(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        with pytest.raises(ValueError, match="condition"):
            db.create_study(session, name="tiny", design={}, runs=_runs(4, bad_at=3))
        session.rollback()
    with sessions() as session:
        assert db.list_studies(session) == []
        assert db.list_runs(session) == []


def test_cancel_study_cancels_only_its_live_runs(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        study_id, run_ids = db.create_study(session, name="s", design={}, runs=_runs(3))
        other = db.create_run(session, config={}, seed=9)
        db.set_run_status(session, run_ids[0], "finished")
        session.commit()
    with sessions() as session:
        assert db.cancel_study(session, study_id) == run_ids[1:]
        session.commit()
    with sessions() as session:
        statuses = [db.get_run(session, run_id) for run_id in [*run_ids, other]]
        assert [run.status for run in statuses if run is not None] == [
            "finished",
            "cancelled",
            "cancelled",
            "queued",
        ]
        assert db.cancel_study(session, study_id) == []
        with pytest.raises(db.NotFoundError, match="study_id"):
            db.cancel_study(session, study_id + 1)


def test_deleting_a_study_keeps_its_runs(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        study_id, run_ids = db.create_study(session, name="s", design={}, runs=_runs(2))
        session.commit()
    with sessions() as session:
        assert db.delete_study(session, study_id)
        assert not db.delete_study(session, study_id)
        session.commit()
    with sessions() as session:
        runs = db.list_runs(session)
    assert [(run.id, run.study_id, run.condition) for run in runs] == [
        (run_ids[0], None, "learning_budget=1"),
        (run_ids[1], None, "learning_budget=2"),
    ]


def test_best_so_far_of_runs_is_each_runs_last_best(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        _, run_ids = db.create_study(session, name="s", design={}, runs=_runs(2))
        session.commit()
        assert db.best_so_far_of_runs(session, run_ids) == {}
        assert db.best_so_far_of_runs(session, []) == {}
