"""Engines and sessions: one place decides how robofarm talks to its database.

The URL comes from the caller, else ``ROBOFARM_DATABASE_URL``, else a SQLite file in the
current directory, so a laptop run needs no setup and a farm points every process at one
PostgreSQL server. SQLite is tuned for several processes sharing one file (WAL so readers
never block the writer, a busy timeout so writers queue instead of failing, foreign keys so
``ON DELETE CASCADE`` works); PostgreSQL gets ``pool_pre_ping`` so a server restart costs a
reconnect instead of a dead pooled connection.
"""

from __future__ import annotations

import os
import re
import sqlite3
import time
from typing import Any

from sqlalchemy import URL, Engine, create_engine, event, make_url
from sqlalchemy.exc import ArgumentError, NoSuchModuleError

__all__ = [
    "DEFAULT_DATABASE_URL",
    "ENV_DATABASE_URL",
    "ENV_PASSWORD_FILE",
    "SQLITE_BUSY_TIMEOUT_MS",
    "make_engine",
    "parse_url",
    "resolve_url",
]

ENV_DATABASE_URL = "ROBOFARM_DATABASE_URL"
ENV_PASSWORD_FILE = "ROBOFARM_DATABASE_PASSWORD_FILE"
"""A file holding the PostgreSQL password (a Docker secret), so it stays out of the URL,
the environment and ``ps``; used only when the URL itself carries no password."""
DEFAULT_DATABASE_URL = "sqlite:///robofarm.sqlite"
SQLITE_BUSY_TIMEOUT_MS = 30_000
"""How long a SQLite writer waits for the lock before ``database is locked`` (30 s)."""


_POSTGRES_DRIVERS: frozenset[str | None] = frozenset({None, "psycopg"})
_SQLITE_DRIVERS: frozenset[str | None] = frozenset({None, "pysqlite"})


def resolve_url(url: str | URL | None = None) -> str | URL:
    """The URL to use: the argument, else the environment, else the embedded default."""
    if url is not None:
        return url
    from_env = os.environ.get(ENV_DATABASE_URL, "").strip()
    return from_env or DEFAULT_DATABASE_URL


def parse_url(url: str | URL | None = None) -> URL:
    """Parse and normalise a database URL, or raise ``ValueError("database url: ...")``.

    Only SQLite (pysqlite) and PostgreSQL (psycopg 3) are supported, because those are the
    two the schema and the lease queries are tested on. ``postgresql://`` and
    ``postgres://`` are taken to mean psycopg 3, the driver robofarm installs.
    """
    raw = resolve_url(url)
    if isinstance(raw, str) and not raw.strip():
        raise ValueError("database url: empty")
    try:
        parsed = make_url(raw)
    except (ArgumentError, ValueError) as error:  # ValueError: e.g. a non-numeric port
        raise ValueError(f"database url: cannot parse {_mask(str(raw))!r} ({error})") from None
    backend, _, driver = parsed.drivername.partition("+")
    driver_or_none = driver or None
    shown = parsed.render_as_string(hide_password=True)
    if backend in ("postgresql", "postgres"):
        if driver_or_none not in _POSTGRES_DRIVERS:
            raise ValueError(
                f"database url: unsupported PostgreSQL driver {driver!r} in {shown!r} "
                "(use postgresql+psycopg://)"
            )
        parsed = parsed.set(drivername="postgresql+psycopg")
        if not parsed.database:
            raise ValueError(f"database url: no database name in {shown!r}")
        if parsed.port is not None and not 0 < parsed.port < 65536:
            raise ValueError(f"database url: port {parsed.port} out of range in {shown!r}")
        parsed = _with_password_file(parsed)
    elif backend == "sqlite":
        if driver_or_none not in _SQLITE_DRIVERS:
            raise ValueError(
                f"database url: unsupported SQLite driver {driver!r} in {shown!r} "
                "(use sqlite:///path)"
            )
    else:
        raise ValueError(
            f"database url: unsupported dialect {backend!r} in {shown!r} "
            "(use sqlite:///path or postgresql+psycopg://user@host/db)"
        )
    return parsed


def _with_password_file(parsed: URL) -> URL:
    path = os.environ.get(ENV_PASSWORD_FILE, "").strip()
    if parsed.password is not None or not path:
        return parsed
    try:
        with open(path, encoding="utf-8") as handle:
            password = handle.read().strip()
    except OSError as error:
        raise ValueError(f"{ENV_PASSWORD_FILE}={path}: cannot read ({error.strerror})") from None
    if not password:
        raise ValueError(f"{ENV_PASSWORD_FILE}={path}: the file is empty")
    return parsed.set(password=password)


def _mask(raw: str) -> str:
    """``raw`` with any password (``//user:password@``) hidden, for error messages."""
    return re.sub(r"(//[^/:@]*:)[^@/]*@", r"\1***@", raw)


def _sqlite_on_connect(dbapi_connection: Any, _record: Any) -> None:
    """Per-connection SQLite settings. The busy timeout comes first so that everything
    after it waits for a concurrent process instead of failing."""
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys = ON")
        _use_wal(cursor)
        # With WAL, NORMAL never corrupts the file; a power cut may lose the last commits,
        # which the coordinator redoes on resume (results are deterministic).
        cursor.execute("PRAGMA synchronous = NORMAL")
    finally:
        cursor.close()


def _use_wal(cursor: Any) -> None:
    """Switch the file to WAL (persistent, so usually it already is).

    Switching needs an exclusive lock and SQLite does not apply the busy timeout to it: two
    processes opening a new file at once would see ``database is locked``. So wait here,
    re-checking, since the other process is most likely doing the very same switch.
    """
    deadline = time.monotonic() + SQLITE_BUSY_TIMEOUT_MS / 1000
    while True:
        try:
            mode = str(cursor.execute("PRAGMA journal_mode").fetchone()[0]).lower()
            if mode in ("wal", "memory"):
                return
            cursor.execute("PRAGMA journal_mode = WAL")
            return
        except sqlite3.OperationalError as error:
            message = str(error).lower()
            if ("locked" not in message and "busy" not in message) or (time.monotonic() > deadline):
                raise
        time.sleep(0.02)


def make_engine(url: str | URL | None = None, **kwargs: Any) -> Engine:
    """An engine for ``url`` (see ``resolve_url``), configured for robofarm's access pattern.

    Extra keyword arguments go to ``sqlalchemy.create_engine`` (e.g. ``echo=True``).
    In-memory SQLite (``sqlite://``) gives each thread its own empty database, so use a
    file for anything with more than one thread (the coordinator's heartbeat is one).
    Raises ``ValueError("database url: ...")`` for an unparsable URL or an unsupported
    dialect or driver, so callers can map it to exit code 2 / HTTP 422.
    """
    parsed = parse_url(url)
    options: dict[str, Any] = {}
    if parsed.get_backend_name() == "postgresql":
        options["pool_pre_ping"] = True
    options.update(kwargs)
    try:
        engine = create_engine(parsed, **options)
    except (ArgumentError, NoSuchModuleError) as error:
        shown = parsed.render_as_string(hide_password=True)
        raise ValueError(f"database url: {shown!r}: {error}") from None
    if engine.dialect.name == "sqlite":
        event.listen(engine, "connect", _sqlite_on_connect)
    return engine
