"""How a command names its database to the user.

Three rules every command that opens a database follows, kept in one place: an error
names the database it looked in (the URL, any password hidden), a hint suggesting another
robofarm command carries the same ``--db`` (none when the default was used, so that the
suggestion opens the database this command opened), and a command that only reads never
creates a SQLite file by opening a path that is not there.
"""

from __future__ import annotations

import shlex
from pathlib import Path

from sqlalchemy import URL, make_url

from robofarm import db

__all__ = ["db_option", "require_existing", "shown"]


def shown(url: str | URL | None) -> str:
    """The database ``url`` resolves to (the argument, else ``$ROBOFARM_DATABASE_URL``,
    else the default file) as a URL with any password hidden, for messages."""
    return db.parse_url(url).render_as_string(hide_password=True)


def db_option(url: str | URL | None) -> str:
    """`` --db URL`` to append to a suggested command, or ``""`` when no ``--db`` was
    given: the suggested command then resolves the same default or environment variable.

    The URL is the one given (not normalised, so the user recognises it), any password
    hidden (hints land in terminals and logs), quoted for a POSIX shell."""
    if url is None:
        return ""
    given = url if isinstance(url, URL) else make_url(url)
    return " --db " + shlex.quote(given.render_as_string(hide_password=True))


def require_existing(url: str | URL | None) -> URL:
    """The parsed ``url``, or a ``ValueError`` if it names a SQLite file that is not there.

    Opening a missing SQLite path creates an empty database (and its -wal and -shm files),
    so a typo in ``--db`` would list no runs or miss the one asked for, blaming the run
    instead of the path, and leave a stray file behind. In-memory databases and SQLite URI
    filenames (``?uri=true``) are let through; PostgreSQL refuses a missing database itself.
    """
    parsed = db.parse_url(url)
    path = parsed.database
    if (
        parsed.get_backend_name() == "sqlite"
        and path
        and path != ":memory:"
        and "uri" not in parsed.query
        and not Path(path).is_file()
    ):
        raise ValueError(
            f"--db: {path}: no such file (`robofarm run{db_option(url)}` creates a database)"
        )
    return parsed
