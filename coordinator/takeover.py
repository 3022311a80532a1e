"""Taking a run over from a coordinator that is known to be dead.

A lease exists so that a run is never driven twice, and normally a successor waits for it
to expire (60 s). But when the holder ran on this very host, whether it still lives can be
asked directly: the owner string is ``host:pid:nonce`` (``runner.default_owner``), and
``os.kill(pid, 0)`` answers for a local pid. A holder that is gone (SIGKILL, a crash) is
then not waited for: its lease is expired on the spot, and the normal claim takes it.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import update
from sqlalchemy.orm import Session

from robofarm import db


@dataclass(frozen=True, slots=True)
class Holder:
    """Who an owner string names: its host and pid (None when it is not ours to read)."""

    host: str
    pid: int

    @classmethod
    def parse(cls, owner: str | None) -> Holder | None:
        if not owner:
            return None
        parts = owner.split(":")
        if len(parts) < 3 or not parts[-2].isdigit():
            return None
        return cls(host=":".join(parts[:-2]), pid=int(parts[-2]))

    def is_dead_here(self) -> bool:
        """True only when the holder ran on this host and its process no longer exists
        (a live process of another user counts as alive)."""
        if self.host != socket.gethostname() or self.pid <= 0 or self.pid == os.getpid():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        return False


def expire_dead_lease(session: Session, run_id: int, owner: str) -> bool:
    """Expire ``owner``'s lease on ``run_id`` now, if ``owner`` still holds it; the caller
    has checked that the holder is dead, and commits. One conditional UPDATE: a holder
    that renewed or released meanwhile is left alone."""
    now = datetime.now(UTC)
    stmt = (
        update(db.Run)
        .where(db.Run.id == run_id, db.Run.lease_owner == owner, db.Run.status == "running")
        .values(lease_expires_at=now, updated_at=now)
        .execution_options(synchronize_session=False)
    )
    result = session.execute(stmt)
    return int(getattr(result, "rowcount", 0) or 0) == 1


def release_own_leases(session: Session) -> list[str]:
    """Drop every lease this process holds (its runs' and its jobs'), the statuses left
    alone: for a coordinator that must end before its threads can, e.g. when its Ray
    cluster goes down at the moment it is told to stop. The caller commits, then exits."""
    prefix = f"{socket.gethostname()}:{os.getpid()}:"
    released = []
    for kind, table in (("run", db.Run), ("job", db.Job)):
        ids = session.scalars(
            update(table)
            .where(table.lease_owner.startswith(prefix, autoescape=True))
            .values(lease_owner=None, lease_expires_at=None, updated_at=datetime.now(UTC))
            .returning(table.id)
            .execution_options(synchronize_session=False)
        ).all()
        released += [f"{kind} {i}" for i in sorted(ids)]
    return released
