"""Schema migrations: ``migrate()`` brings any robofarm database to the current schema.

Alembic's scripts live inside the package (``db/migrations``) and are located from code,
so no ``alembic.ini`` is needed and an installed robofarm can migrate its own database.

Every process (coordinator, API, CLI) may call ``migrate`` at start-up, possibly at the
same moment. It is idempotent, and it serialises concurrent callers with a lock held for
the whole upgrade so that nobody sees a half-created schema or trips over "table already
exists": ``BEGIN IMMEDIATE`` on SQLite (the file's write lock; the busy timeout makes the
others wait), a transaction-scoped advisory lock on PostgreSQL. The lock is only taken when
the database is not already at head, so a normal start-up never queues behind a writer.

Alembic is loaded only to upgrade: whether a database is at head is one SELECT against
``HEAD`` (kept equal to the newest script's revision by tests/db/test_migrations.py), so a
command that only reads a current database, ``robofarm runs``, does not wait for Alembic.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from sqlalchemy import URL, Connection, Engine, inspect, text

from robofarm.db.engine import make_engine

if TYPE_CHECKING:
    from alembic.config import Config

__all__ = [
    "HEAD",
    "MIGRATIONS_DIR",
    "alembic_config",
    "current_revision",
    "head_revision",
    "migrate",
]

HEAD = "0005"
"""The newest revision of ``db/migrations/versions``: the schema this code reads and writes."""

MIGRATIONS_DIR = Path(__file__).resolve().with_name("migrations")
_PG_MIGRATION_LOCK = 0x726F626F6661726D  # "robofarm" as a 64-bit advisory lock key


def alembic_config(connection: Connection | None = None) -> Config:
    """An Alembic config pointing at the packaged scripts; with ``connection``, env.py
    migrates through it (inside the caller's transaction) instead of opening its own."""
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.attributes["connection"] = connection
    return config


def head_revision() -> str:
    """The revision the code expects the database to be at, as Alembic reads the scripts."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    if head is None:  # only if the packaged scripts were removed
        raise RuntimeError(f"no Alembic revisions found in {MIGRATIONS_DIR}")
    return head


def current_revision(connection: Connection) -> str | None:
    """The database's revision, or None for an empty (never migrated) database."""
    from alembic.runtime.migration import MigrationContext

    return MigrationContext.configure(connection).get_current_revision()


def _stored_revision(connection: Connection) -> str | None:
    """The revision in ``alembic_version`` by plain SQL (None: no such table, or empty)."""
    if not inspect(connection).has_table("alembic_version"):
        return None
    row = connection.execute(text("SELECT version_num FROM alembic_version")).first()
    return None if row is None else str(row[0])


def _lock(connection: Connection) -> None:
    """Take the migration lock; it is released when the connection's transaction ends."""
    if connection.dialect.name == "sqlite":
        # pysqlite starts transactions only before DML; an explicit BEGIN IMMEDIATE takes
        # the write lock now, and the DDL that follows runs inside it.
        connection.exec_driver_sql("BEGIN IMMEDIATE")
    elif connection.dialect.name == "postgresql":
        connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": _PG_MIGRATION_LOCK})


def migrate(engine_or_url: Engine | str | URL | None = None) -> str:
    """Upgrade the database to head and return the head revision.

    Accepts an engine, a URL, or None (``ROBOFARM_DATABASE_URL`` / the default SQLite
    file); an engine made here is disposed before returning. Raises ``ValueError`` for a
    bad URL, like ``make_engine``.
    """
    own_engine = not isinstance(engine_or_url, Engine)
    engine = engine_or_url if isinstance(engine_or_url, Engine) else make_engine(engine_or_url)
    try:
        with engine.connect() as connection:
            if _stored_revision(connection) == HEAD:
                connection.rollback()
                return HEAD
            connection.rollback()
            from alembic import command

            _lock(connection)
            # Alembic re-reads the revision under the lock: if another process has just
            # finished the upgrade, this is a no-op.
            command.upgrade(alembic_config(connection), "head")
            connection.commit()
    finally:
        if own_engine:
            engine.dispose()
    return HEAD
