"""Databases for the db tests, isolated from everything else on the server.

SQLite: each test gets a copy of a freshly migrated file in its own tmp_path. PostgreSQL:
one fresh database ``robofarm_test_<random>`` per test session, migrated once and emptied
before each test (``DELETE FROM runs`` cascades to everything), dropped at the end; tests
that need an unmigrated database get one of their own from ``blank_url``.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from multiprocessing.pool import Pool
from pathlib import Path

import pytest
from sqlalchemy import Engine, create_engine, make_url, text
from sqlalchemy.exc import OperationalError
from sqlalchemy.pool import NullPool

from robofarm import db
from tests.db.processes import CONTENDERS

POSTGRES_ADMIN_URL = os.environ.get(
    "ROBOFARM_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


class PostgresServer:
    """Creates and drops throwaway databases through an autocommit admin connection."""

    def __init__(self, admin_url: str) -> None:
        self.admin_url = admin_url
        # Never pooled: a connection kept from before a server restart (another test
        # restarts PostgreSQL) would be dead when the session's databases are dropped.
        self.admin = create_engine(admin_url, isolation_level="AUTOCOMMIT", poolclass=NullPool)
        self.created: list[str] = []

    def create_database(self) -> str:
        name = f"robofarm_test_{uuid.uuid4().hex[:12]}"
        with self.admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{name}"'))
        self.created.append(name)
        return make_url(self.admin_url).set(database=name).render_as_string(hide_password=False)

    def drop_all(self) -> None:
        with self.admin.connect() as conn:
            for name in self.created:
                conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        self.admin.dispose()


@pytest.fixture(scope="session")
def pg_server() -> Iterator[PostgresServer]:
    server = PostgresServer(POSTGRES_ADMIN_URL)
    try:
        with server.admin.connect():
            pass
    except OperationalError as error:
        pytest.fail(f"PostgreSQL is not reachable at {POSTGRES_ADMIN_URL}: {error}")
    try:
        yield server
    finally:
        server.drop_all()


@pytest.fixture(scope="session")
def pg_migrated_url(pg_server: PostgresServer) -> str:
    url = pg_server.create_database()
    db.migrate(url)
    return url


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("template") / "robofarm.sqlite"
    db.migrate(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def spawn_pool() -> Iterator[Pool]:
    """Worker processes started once (spawn: a clean interpreter, as a second coordinator
    would be) and shared by every test that races processes against each other."""
    with multiprocessing.get_context("spawn").Pool(CONTENDERS) as pool:
        pool.map(time.sleep, [0.0] * CONTENDERS)  # wait until all are up
        yield pool


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


@pytest.fixture
def db_url(backend: str, request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A migrated, empty database of the parametrised backend."""
    if backend == "sqlite":
        template: Path = request.getfixturevalue("sqlite_template")
        path = tmp_path / "robofarm.sqlite"
        shutil.copyfile(template, path)
        return f"sqlite:///{path}"
    url: str = request.getfixturevalue("pg_migrated_url")
    engine = create_engine(url)
    with engine.begin() as conn:
        conn.execute(text("DELETE FROM runs"))
        conn.execute(text("DELETE FROM studies"))
        conn.execute(text("DELETE FROM jobs"))
    engine.dispose()
    return url


@pytest.fixture
def blank_url(backend: str, request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """An empty, never migrated database of the parametrised backend."""
    if backend == "sqlite":
        return f"sqlite:///{tmp_path / 'blank.sqlite'}"
    server: PostgresServer = request.getfixturevalue("pg_server")
    return server.create_database()


@pytest.fixture
def engine(db_url: str) -> Iterator[Engine]:
    made = db.make_engine(db_url)
    yield made
    made.dispose()


@pytest.fixture
def sessions(engine: Engine) -> db.SessionFactory:
    return db.session_factory(engine)


@pytest.fixture
def make_run(sessions: db.SessionFactory) -> Callable[..., int]:
    """Create a committed run and return its id."""

    def make(seed: int = 1, name: str | None = None, **config: object) -> int:
        with sessions() as session:
            run_id = db.create_run(
                session, config={"population_size": 4, **config}, seed=seed, name=name
            )
            session.commit()
        return run_id

    return make
