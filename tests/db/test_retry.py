"""Transient errors cost retries, not the run — including a real PostgreSQL disconnect."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from sqlalchemy import Engine, text
from sqlalchemy.exc import IntegrityError, InterfaceError, OperationalError

from robofarm import db


def _operational(message: str) -> OperationalError:
    return OperationalError("SELECT 1", {}, Exception(message))


def test_retries_transient_errors_with_backoff() -> None:
    waits: list[float] = []
    calls = iter([_operational("database is locked"), _operational("server closed"), None])

    def flaky() -> str:
        error = next(calls)
        if error is not None:
            raise error
        return "ok"

    assert db.with_retries(flaky, attempts=3, delay=0.1, backoff=3.0, sleep=waits.append) == "ok"
    assert waits == pytest.approx([0.1, 0.3])


def test_gives_up_with_transient_error_after_all_attempts() -> None:
    waits: list[float] = []

    def down() -> None:
        raise InterfaceError("SELECT 1", {}, Exception("connection refused"))

    with pytest.raises(db.TransientError, match="after 4 attempts") as caught:
        db.with_retries(down, attempts=4, delay=1.0, max_delay=1.5, sleep=waits.append)
    assert isinstance(caught.value.__cause__, InterfaceError)
    assert waits == [1.0, 1.5, 1.5]


@pytest.mark.parametrize(
    "error",
    [
        IntegrityError("INSERT", {}, Exception("duplicate key")),
        _operational("no such table: runs"),
        KeyError("not a database error"),
    ],
)
def test_other_errors_propagate_at_once(error: BaseException) -> None:
    calls: list[int] = []

    def broken() -> None:
        calls.append(1)
        raise error

    with pytest.raises(type(error)):
        db.with_retries(broken, sleep=lambda _: None)
    assert calls == [1]


def test_argument_errors() -> None:
    with pytest.raises(ValueError, match="attempts: must be an integer >= 1"):
        db.with_retries(lambda: None, attempts=0)
    with pytest.raises(ValueError, match="delay: must be a number >= 0"):
        db.with_retries(lambda: None, delay=-1)


def _terminate_other_backends(engine: Engine) -> int:
    """What a PostgreSQL restart does to robofarm's connections."""
    with engine.connect() as conn:
        killed = conn.execute(
            text(
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                "WHERE datname = current_database() AND pid <> pg_backend_pid()"
            )
        ).scalar_one()
        conn.commit()
    return int(killed)


def _step(sessions: db.SessionFactory, run_id: int, robot_id: int) -> Callable[[], bool]:
    def step() -> bool:
        with sessions() as session:
            outcome = db.RobotResult(float(robot_id), [0.5], 1, 0, [([0.5], 1.0)], 0.0, 0.0, 0.0)
            done = db.record_result(session, run_id, robot_id, outcome)
            session.commit()
            return done

    return step


def _record_through_disconnects(url: str, admin: Engine, *, pre_ping: bool) -> int:
    """Record four results, killing the pooled connection before each; returns how many
    attempts ``with_retries`` needed in all."""
    engine = db.make_engine(url, pool_pre_ping=pre_ping)
    sessions = db.session_factory(engine)
    with sessions() as session:
        run_id = db.create_run(session, config={}, seed=1, name="retry")
        db.add_robots(session, run_id, [db.NewRobot(i, None, 0, "{}") for i in range(4)])
        session.commit()
    attempts = 0
    for robot_id in range(4):
        step = _step(sessions, run_id, robot_id)

        def counted(step: Callable[[], bool] = step) -> bool:
            nonlocal attempts
            attempts += 1
            return step()

        assert _terminate_other_backends(admin) >= 1  # the pooled connection dies
        assert db.with_retries(counted, delay=0.05, sleep=lambda _: None)
    # A retried, already committed write is a no-op, not a duplicate.
    assert not db.with_retries(_step(sessions, run_id, 0))
    with sessions() as session:
        rows = db.robots_of_generation(session, run_id, 0)
        db.delete_run(session, run_id)
        session.commit()
    engine.dispose()
    assert [r.status for r in rows] == ["done"] * 4
    return attempts


@pytest.mark.postgres
def test_terminated_backends_are_survived(pg_migrated_url: str) -> None:
    """With pool_pre_ping (make_engine's default) dead pooled connections are replaced on
    checkout; without it the first attempt fails and with_retries runs it again."""
    admin = db.make_engine(pg_migrated_url)
    try:
        assert _record_through_disconnects(pg_migrated_url, admin, pre_ping=True) == 4
        assert _record_through_disconnects(pg_migrated_url, admin, pre_ping=False) > 4
    finally:
        admin.dispose()
