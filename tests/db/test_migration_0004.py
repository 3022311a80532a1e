"""Revision 0004 on a database holding runs: the job tables appear, the runs keep every
row, and the downgrade drops the job tables whole."""

from __future__ import annotations

from alembic import command
from sqlalchemy import Engine, inspect

from robofarm import db
from robofarm.db.migration import alembic_config
from tests.db.test_migration_0002 import _old_runs

JOB_TABLES = {"jobs", "job_tasks", "job_samples"}


def _to(engine: Engine, revision: str, *, down: bool = False) -> None:
    with engine.begin() as conn:
        (command.downgrade if down else command.upgrade)(alembic_config(conn), revision)


def test_upgrade_adds_job_tables_and_keeps_runs(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    try:
        _to(engine, "0003")
        ids = _old_runs(engine, [{"physics": "paper"}])
        _to(engine, "0004")
        assert set(inspect(engine).get_table_names()) >= JOB_TABLES
        with engine.connect() as conn:
            kept = conn.exec_driver_sql("SELECT id FROM runs").scalars().all()
        assert kept == ids

        _to(engine, "0003", down=True)
        assert JOB_TABLES.isdisjoint(inspect(engine).get_table_names())
        with engine.connect() as conn:
            assert conn.exec_driver_sql("SELECT count(*) FROM runs").scalar_one() == 1
        _to(engine, "0004")  # and up again
    finally:
        engine.dispose()
