"""Shared fixtures: databases (SQLite file, fresh Postgres database) and tiny run configs."""

from __future__ import annotations

import os
import subprocess
import threading
import uuid
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.exc import OperationalError
from sqlalchemy.pool import NullPool

from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.worker.task import TaskRequest, TaskResult

if TYPE_CHECKING:
    from robofarm import db

POSTGRES_ADMIN = os.environ.get(
    "ROBOFARM_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)

TINY = {
    "population_size": 4,
    "offspring_size": 4,
    "tournament_size": 2,
    "learning_budget": 2,
    "generations": 2,
    "max_evaluations": None,
    "physics": "fast",
    "duration": 1.0,
}


def postgres_server_up() -> bool:
    """Whether the server answers now (no pooled connection kept: it may restart)."""
    engine = create_engine(POSTGRES_ADMIN, poolclass=NullPool, connect_args={"connect_timeout": 2})
    try:
        with engine.connect():
            return True
    except OperationalError:
        return False
    finally:
        engine.dispose()


@pytest.fixture
def sqlite_url(tmp_path) -> str:  # type: ignore[no-untyped-def]
    return f"sqlite:///{tmp_path / 'robofarm.sqlite'}"


@pytest.fixture
def postgres_url() -> Iterator[str]:
    if not postgres_server_up():
        pytest.fail(
            f"PostgreSQL is not reachable at {POSTGRES_ADMIN}: start it (see CONTRIBUTING.md)"
        )
    name = f"robofarm_t_{uuid.uuid4().hex[:10]}"
    # No pooled connection: the server may restart in between (test_postgres_restart).
    admin = create_engine(POSTGRES_ADMIN, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    url = POSTGRES_ADMIN.rsplit("/", 1)[0] + f"/{name}"
    try:
        yield url
    finally:
        with admin.connect() as conn:
            conn.execute(
                text(
                    "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                    "WHERE datname = :n AND pid <> pg_backend_pid()"
                ),
                {"n": name},
            )
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}"'))
        admin.dispose()


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest) -> str:
    name = "sqlite_url" if request.param == "sqlite" else "postgres_url"
    url: str = request.getfixturevalue(name)
    return url


def robofarm_command() -> list[str]:
    import sys

    return [sys.executable, "-m", "robofarm"]


def run_cli(
    *args: str, env: dict[str, str] | None = None, timeout: float = 300
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*robofarm_command(), *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )


def dump_run_at(url: str, run_id: int) -> dict[str, Any]:
    """``db.dump_run`` of a run in the database at ``url``, on an engine of its own."""
    from robofarm import db

    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            return db.dump_run(session, run_id)
    finally:
        engine.dispose()


def run_row_at(url: str, run_id: int) -> db.RunRow:
    """The run's row in the database at ``url``, on an engine of its own (it must exist)."""
    from robofarm import db

    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            row = db.get_run(session, run_id)
    finally:
        engine.dispose()
    assert row is not None, f"run {run_id} is not in {url}"
    return row


class Crash(Exception):
    """Stands in for a coordinator dying after some results are recorded."""


class CrashingDispatcher:
    """Evaluates for real and raises ``Crash`` once ``after`` results have been handed out."""

    def __init__(self, after: int) -> None:
        self.left = after
        self._local = LocalDispatcher()

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for result in self._local.run(requests):
            if self.left == 0:
                raise Crash
            self.left -= 1
            yield result

    def close(self) -> None:
        return None


def done_by_node(url: str, run_id: int) -> dict[str | None, int]:
    """Robots with a result, by the hostname of the node that evaluated them (the farm and
    container tests' check that work reached the node they meant)."""
    from sqlalchemy import func, select

    from robofarm import db
    from robofarm.db.models import Robot

    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(
                select(Robot.node, func.count())
                .where(Robot.run_id == run_id, Robot.status != "pending")
                .group_by(Robot.node)
            ).all()
    finally:
        engine.dispose()
    return {node: int(count) for node, count in rows}


def samples_per_robot(url: str, run_id: int) -> dict[int, int]:
    """Stored learning samples per robot of the run (a robot evaluated twice has twice)."""
    from sqlalchemy import func, select

    from robofarm import db
    from robofarm.db.models import Sample

    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(
                select(Sample.robot_id, func.count())
                .where(Sample.run_id == run_id)
                .group_by(Sample.robot_id)
            ).all()
    finally:
        engine.dispose()
    return {int(robot): int(count) for robot, count in rows}
