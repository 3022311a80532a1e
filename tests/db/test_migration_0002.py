"""Revision 0002 on a database that holds runs recorded under 0001: the new columns appear,
the old runs' configs name the physics and budget rule they ran with, and a downgrade
gives the 0001 configs back."""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from alembic import command
from sqlalchemy import Engine, inspect

from robofarm import db
from robofarm.db.migration import alembic_config

OLD_CONFIGS: list[dict[str, Any]] = [
    {"population_size": 4, "physics": "paper", "duration": 30.0},
    {"population_size": 4, "physics": "fast", "generations": 2},
    {"population_size": 4},  # no physics key: only the budget rule is added
    {"physics": "fast", "budget_rule": "lenient"},  # a rule already written is kept
    {"physics": "paper", "nested": {"physics": "fast"}},  # only the top level is renamed
]
NEW_CONFIGS: list[dict[str, Any]] = [
    {"population_size": 4, "physics": "paper-v1", "duration": 30.0, "budget_rule": "strict"},
    {"population_size": 4, "physics": "fast-v1", "generations": 2, "budget_rule": "strict"},
    {"population_size": 4, "budget_rule": "strict"},
    {"physics": "fast-v1", "budget_rule": "lenient"},
    {"physics": "paper-v1", "nested": {"physics": "fast"}, "budget_rule": "strict"},
]


def _to(engine: Engine, revision: str, *, down: bool = False) -> None:
    with engine.begin() as conn:
        step = command.downgrade if down else command.upgrade
        step(alembic_config(conn), revision)


# The runs table as 0001 and 0002 know it: today's ``db`` queries name later columns.
_RUNS = sa.table(
    "runs",
    sa.column("id", sa.Integer()),
    sa.column("config", sa.JSON()),
    sa.column("seed", sa.BigInteger()),
    sa.column("status", sa.String()),
    sa.column("created_at", sa.DateTime()),
    sa.column("updated_at", sa.DateTime()),
)


def _old_runs(engine: Engine, configs: list[dict[str, Any]]) -> list[int]:
    now = sa.func.current_timestamp()
    with engine.begin() as conn:
        return [
            int(
                conn.execute(
                    _RUNS.insert()
                    .values(config=config, seed=i, status="queued", created_at=now, updated_at=now)
                    .returning(_RUNS.c.id)
                ).scalar_one()
            )
            for i, config in enumerate(configs)
        ]


def _configs(engine: Engine, ids: list[int]) -> list[dict[str, Any]]:
    with engine.connect() as conn:
        rows = dict(conn.execute(sa.select(_RUNS.c.id, _RUNS.c.config)).all())
    return [rows[i] for i in ids]


def _columns(engine: Engine, table: str) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns(table)}


def test_upgrade_from_0001_rewrites_old_runs(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    try:
        _to(engine, "0001")
        assert "diversity_paper" not in _columns(engine, "generation_stats")
        ids = _old_runs(engine, OLD_CONFIGS)

        _to(engine, "0002")
        assert _configs(engine, ids) == NEW_CONFIGS
        assert "diversity_paper" in _columns(engine, "generation_stats")
        assert "zeroed_by" in _columns(engine, "samples")

        _to(engine, "0001", down=True)
        assert _configs(engine, ids) == OLD_CONFIGS
        assert "diversity_paper" not in _columns(engine, "generation_stats")
        assert "zeroed_by" not in _columns(engine, "samples")
    finally:
        engine.dispose()


def test_upgrade_of_an_empty_0001_database(blank_url: str) -> None:
    engine = db.make_engine(blank_url)
    try:
        _to(engine, "0001")
        assert db.migrate(engine) == db.head_revision()
        with db.session_factory(engine)() as session:
            assert db.list_runs(session) == []
    finally:
        engine.dispose()
