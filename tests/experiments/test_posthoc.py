"""Planning a post-hoc job: a study's runs in order, and the refusals, each naming the
argument (a run with no generation, a live run's 'last', runs of different physics, a
generation a run has not reached)."""

from __future__ import annotations

import pytest

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.experiments.posthoc import PosthocRequest, plan_posthoc
from tests.conftest import TINY
from tests.coordinator.job_helpers import finished_run, sessions_at


@pytest.fixture
def sessions(sqlite_url: str) -> db.SessionFactory:
    return sessions_at(sqlite_url)


def _queued(sessions: db.SessionFactory, **overrides: object) -> int:
    config = build_config(preset="quick", overrides={**TINY, **overrides})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=1)
        session.commit()
    return run_id


def _plan(sessions: db.SessionFactory, **request: object) -> object:
    with sessions() as session:
        return plan_posthoc(session, PosthocRequest(**request))  # type: ignore[arg-type]


def test_a_study_gives_every_run_population_in_run_order(sessions: db.SessionFactory) -> None:
    first, second = finished_run(sessions, seed=1), finished_run(sessions, seed=2)
    with sessions() as session:
        study_id, (spare,) = db.create_study(
            session,
            name="s",
            design={"name": "s"},
            runs=[db.NewStudyRun(config={"physics": "fast"}, seed=9, condition="c")],
        )
        for run_id in (second, first):
            session.execute(
                db.Run.__table__.update().where(db.Run.id == run_id).values(study_id=study_id)
            )
        session.execute(db.Run.__table__.delete().where(db.Run.id == spare))
        session.commit()
    plan = _plan(sessions, study=study_id, samples=2, generation=1)
    tasks = plan.tasks  # type: ignore[attr-defined]
    assert [t.source_run_id for t in tasks] == [first] * 4 + [second] * 4
    assert [t.idx for t in tasks] == list(range(8))
    assert {t.source_generation for t in tasks} == {1}


def test_refusals_name_the_argument(sessions: db.SessionFactory) -> None:
    done = finished_run(sessions)
    queued = _queued(sessions)
    with pytest.raises(ValueError, match=f"runs: run {queued} has no completed generation"):
        _plan(sessions, runs=(queued,))
    with pytest.raises(ValueError, match=r"generation: run \d+ has no generation 5"):
        _plan(sessions, runs=(done,), generation=5)
    other = finished_run(sessions, duration=2.0)
    with pytest.raises(ValueError, match=r"runs: run \d+ simulates"):
        _plan(sessions, runs=(done, other))
    with pytest.raises(ValueError, match="samples"):
        PosthocRequest(runs=(done,), samples=0)
    with pytest.raises(ValueError, match="runs: give run ids or a study"):
        PosthocRequest()


def test_last_of_a_live_run_is_refused(sessions: db.SessionFactory) -> None:
    run_id = finished_run(sessions)
    with sessions() as session:
        db.set_run_status(session, run_id, "running")
        session.commit()
    with pytest.raises(ValueError, match=r"generation: run \d+ is running"):
        _plan(sessions, runs=(run_id,))
    assert _plan(sessions, runs=(run_id,), generation=2) is not None
