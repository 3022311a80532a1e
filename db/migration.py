"""Schema migrations: ``migrate()`` brings any robofarm database to the current schema.

Alembic's scripts live inside the package (``db/migrations``) and are located from code,
so no ``alembic.ini`` is needed and an installed robofarm can migrate its own database.

Every process (coordinator, API, CLI) may call ``migrate`` at start-up, possibly at the
same moment. It is idempotent, and it serialises concurrent callers with a lock held for
the whole upgrade so that nobody sees a half-created schema or trips over "table already
exists": ``BEGIN IMMEDIATE`` on SQLite (the file's write lock; the busy timeout makes the
others wait), a transaction-scoped advisory lock on PostgreSQL. The lock is only taken when
the database is not already at head, so a normal start-up never queues behind a writer.
"""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import URL, Connection, Engine, text

from robofarm.db.engine import make_engine

__all__ = ["MIGRATIONS_DIR", "alembic_config", "current_revision", "head_revision", "migrate"]

MIGRATIONS_DIR = Path(__file__).resolve().with_name("migrations")
_PG_MIGRATION_LOCK = 0x726F626F6661726D  # "robofarm" as a 64-bit advisory lock key


def alembic_config(connection: Connection | None = None) -> Config:
    """An Alembic config pointing at the packaged scripts; with ``connection``, env.py
    migrates through it (inside the caller's transaction) instead of opening its own."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.attributes["connection"] = connection
    return config


def head_revision() -> str:
    """The revision the code expects the database to be at."""
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    if head is None:  # only if the packaged scripts were removed
        raise RuntimeError(f"no Alembic revisions found in {MIGRATIONS_DIR}")
    return head


def current_revision(connection: Connection) -> str | None:
    """The database's revision, or None for an empty (never migrated) database."""
    return MigrationContext.configure(connection).get_current_revision()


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
    head = head_revision()
    try:
        with engine.connect() as connection:
            if current_revision(connection) == head:
                connection.rollback()
                return head
            connection.rollback()
            _lock(connection)
            # Alembic re-reads the revision under the lock: if another process has just
            # finished the upgrade, this is a no-op.
            command.upgrade(alembic_config(connection), "head")
            connection.commit()
    finally:
        if own_engine:
            engine.dispose()
    return head
