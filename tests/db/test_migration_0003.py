"""Revision 0003 on a database holding runs: the studies table and the runs' study and
condition columns appear (NULL for the old runs, which keep every robot), and go again."""

from __future__ import annotations

from alembic import command
from sqlalchemy import Engine, inspect

from robofarm import db
from robofarm.db.migration import alembic_config
from tests.db.test_migration_0002 import _old_runs


def _to(engine: Engine, revision: str, *, down: bool = False) -> None:
    with engine.begin() as conn:
        (command.downgrade if down else command.upgrade)(alembic_config(conn), revision)


def _columns(engine: Engine) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns("runs")}


def test_upgrade_keeps_old_runs_as_runs_of_no_study(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    try:
        _to(engine, "0002")
        _old_runs(engine, [{"physics": "paper"}, {"physics": "fast"}])
        _to(engine, "0003")
        with engine.connect() as conn:
            rows = conn.exec_driver_sql("SELECT study_id, condition FROM runs").all()
        assert [tuple(r) for r in rows] == [(None, None)] * 2
        assert "studies" in inspect(engine).get_table_names()

        _to(engine, "0002", down=True)
        assert {"study_id", "condition"}.isdisjoint(_columns(engine))
        assert "studies" not in inspect(engine).get_table_names()
        with engine.connect() as conn:
            assert conn.exec_driver_sql("SELECT count(*) FROM runs").scalar_one() == 2
        _to(engine, "0003")  # and up again
    finally:
        engine.dispose()
