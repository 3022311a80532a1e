"""Migrations create exactly the models' schema, idempotently, even when raced."""

from __future__ import annotations

import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.pool import Pool
from pathlib import Path

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from robofarm import db
from robofarm.db.migration import alembic_config
from tests.db.processes import CONTENDERS, race, wait_until

TABLES = {
    "runs",
    "robots",
    "population",
    "generation_stats",
    "samples",
    "studies",
    "jobs",
    "job_tasks",
    "job_samples",
    "alembic_version",
}


def _tables(url: str) -> set[str]:
    engine = db.make_engine(url)
    try:
        return set(inspect(engine).get_table_names())
    finally:
        engine.dispose()


def test_migrated_schema_equals_models(blank_url: str) -> None:
    assert db.migrate(blank_url) == db.head_revision()
    engine = db.make_engine(blank_url)
    with engine.connect() as conn:
        context = MigrationContext.configure(
            conn, opts={"compare_type": True, "compare_server_default": True}
        )
        assert compare_metadata(context, db.Base.metadata) == []
        assert db.current_revision(conn) == db.head_revision()
    engine.dispose()
    assert _tables(blank_url) == TABLES


def test_migrate_is_idempotent_and_accepts_an_engine(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    db.migrate(engine)
    with db.session_factory(engine)() as session:
        run_id = db.create_run(session, config={"a": 1}, seed=5, name="kept")
        session.commit()
    db.migrate(engine)
    db.migrate(blank_url)
    with db.session_factory(engine)() as session:
        row = db.get_run(session, run_id)
    assert row is not None and row.name == "kept"
    engine.dispose()


def test_concurrent_migrations_in_threads(blank_url: str) -> None:
    barrier = threading.Barrier(4)

    def worker() -> str:
        engine = db.make_engine(blank_url)
        try:
            barrier.wait()
            return db.migrate(engine)
        finally:
            engine.dispose()

    with ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(worker) for _ in range(4)]
        heads = [future.result() for future in futures]  # re-raises a worker's error
    assert heads == [db.head_revision()] * 4
    assert _tables(blank_url) == TABLES


def _migrate_at(url: str, start_at: float) -> str:
    wait_until(start_at)
    return db.migrate(url)


def _connect_at(url: str, start_at: float) -> str:
    wait_until(start_at)
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            return str(conn.exec_driver_sql("PRAGMA journal_mode").scalar())
    finally:
        engine.dispose()


def test_concurrent_migrations_in_processes_on_sqlite(spawn_pool: Pool, tmp_path: Path) -> None:
    for i in range(3):
        url = f"sqlite:///{tmp_path / f'shared{i}.sqlite'}"
        assert race(spawn_pool, _migrate_at, url) == [db.head_revision()] * CONTENDERS
        assert _tables(url) == TABLES


def test_new_sqlite_file_opened_by_many_processes_at_once(spawn_pool: Pool, tmp_path: Path) -> None:
    """Switching a new file to WAL needs an exclusive lock that SQLite does not wait for;
    make_engine's connect hook waits instead of failing with "database is locked"."""
    for i in range(10):
        url = f"sqlite:///{tmp_path / f'fresh{i}.sqlite'}"
        assert race(spawn_pool, _connect_at, url) == ["wal"] * CONTENDERS


def test_downgrade_then_upgrade(blank_url: str) -> None:

    engine = db.make_engine(blank_url)
    db.migrate(engine)
    with engine.begin() as conn:
        command.downgrade(alembic_config(conn), "base")
    assert _tables(blank_url) == {"alembic_version"}
    db.migrate(engine)
    assert _tables(blank_url) == TABLES
    engine.dispose()


@pytest.mark.parametrize("url", ["sqlite://"])
def test_in_memory_sqlite_migrates(url: str) -> None:
    engine = db.make_engine(url)
    db.migrate(engine)
    assert set(inspect(engine).get_table_names()) == TABLES
    engine.dispose()


def test_the_head_a_current_database_is_checked_against_is_the_newest_script() -> None:
    """``migrate`` decides "already current" by comparing with ``HEAD`` without Alembic; a
    new migration script must move it, or databases would never be upgraded to it."""
    from robofarm.db.migration import HEAD

    assert db.head_revision() == HEAD


def test_a_current_database_is_opened_without_loading_alembic(blank_url: str) -> None:
    """Reading a current database (``robofarm runs``) must not pay for Alembic's import."""
    db.migrate(blank_url)
    code = (
        "import sys\n"
        "from robofarm import db\n"
        f"db.migrate({blank_url!r})\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'alembic'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"
