"""Revision 0005 on a database holding runs: the stack columns appear empty, old runs read
back with an unknown stack, a new run stores its stack and a robot its node's fingerprint,
and the downgrade drops the columns and keeps every row."""

from __future__ import annotations

from alembic import command
from sqlalchemy import Engine, inspect

from robofarm import db
from robofarm.db.migration import alembic_config
from robofarm.worker.stack import current
from tests.db.test_migration_0002 import _old_runs


def _to(engine: Engine, revision: str, *, down: bool = False) -> None:
    with engine.begin() as conn:
        (command.downgrade if down else command.upgrade)(alembic_config(conn), revision)


def _columns(engine: Engine, table: str) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns(table)}


def test_old_runs_have_an_unknown_stack_and_new_ones_record_theirs(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    try:
        _to(engine, "0004")
        (old,) = _old_runs(engine, [{"physics": "paper"}])
        _to(engine, "0005")
        stack = current(native_filter=False).as_dict()
        with db.session_factory(engine)() as session:
            before = db.get_run(session, old)
            new = db.create_run(session, config={"physics": "fast"}, seed=1, stack=stack)
            db.add_robots(
                session, new, [db.NewRobot(robot_id=0, parent_id=None, generation=0, genome="{}")]
            )
            session.commit()
            after = db.get_run(session, new)
        assert before is not None and (before.stack, before.fingerprint) == (None, None)
        assert after is not None and after.stack == stack
        assert after.fingerprint == stack["fingerprint"]

        _to(engine, "0004", down=True)
        assert {"stack", "fingerprint", "waiting"}.isdisjoint(_columns(engine, "runs"))
        assert "fingerprint" not in _columns(engine, "robots")
        with engine.connect() as conn:
            assert conn.exec_driver_sql("SELECT count(*) FROM runs").scalar_one() == 2
        _to(engine, "0005")  # and up again
    finally:
        engine.dispose()
