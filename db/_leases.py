"""The lease, one mechanism for the two things coordinators drive: runs and jobs.

A row is driven by whoever holds its lease (``lease_owner`` until ``lease_expires_at``).
Each change is one conditional UPDATE, so of two coordinators racing for a row exactly one
wins, on SQLite and PostgreSQL alike. ``db.runs`` and ``db.jobs`` name these for their
table (``claim_run``, ``claim_job``, ...); the rules are the same.
"""

from __future__ import annotations

from datetime import datetime
from typing import Final, TypeAlias

from sqlalchemy import ColumnElement, func, or_, select, update
from sqlalchemy.orm import Session

from robofarm.db._checks import _now, _owner, _ttl
from robofarm.db._sql import _rowcount, _utc
from robofarm.db.errors import NotFoundError
from robofarm.db.models import TERMINAL_RUN_STATUSES, Job, Run

Leased: TypeAlias = type[Run] | type[Job]
CLAIMABLE: Final = ("queued", "running")


def _label(table: Leased) -> str:
    return "run" if table is Run else "job"


def lease_free(table: Leased, owner: str, now: datetime) -> ColumnElement[bool]:
    """No lease, an expired one, or ``owner``'s own."""
    return or_(
        table.lease_owner.is_(None),
        table.lease_owner == owner,
        table.lease_expires_at.is_(None),
        table.lease_expires_at <= _utc(now),
    )


def claim(
    session: Session,
    table: Leased,
    row_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Take (or re-take) the lease; True iff ``owner`` now holds it. The row is then
    ``running`` (``started_at`` set the first time) until ``now + ttl_seconds``."""
    who, ttl, moment = _owner(owner), _ttl(ttl_seconds), _now(now)
    stmt = (
        update(table)
        .where(table.id == row_id, table.status.in_(CLAIMABLE), lease_free(table, who, moment))
        .values(
            status="running",
            started_at=func.coalesce(table.started_at, _utc(moment)),
            lease_owner=who,
            lease_expires_at=moment + ttl,
            updated_at=moment,
        )
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def renew(
    session: Session,
    table: Leased,
    row_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Extend ``owner``'s lease; False once the row is not running or not ``owner``'s."""
    who, ttl, moment = _owner(owner), _ttl(ttl_seconds), _now(now)
    stmt = (
        update(table)
        .where(table.id == row_id, table.status == "running", table.lease_owner == who)
        .values(lease_expires_at=moment + ttl, updated_at=moment)
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def release(session: Session, table: Leased, row_id: int, owner: str) -> bool:
    """Give up ``owner``'s lease, the status left alone; False if ``owner`` did not hold it."""
    stmt = (
        update(table)
        .where(table.id == row_id, table.lease_owner == _owner(owner))
        .values(lease_owner=None, lease_expires_at=None, updated_at=_now(None))
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def cancelled_values(moment: datetime) -> dict[str, object]:
    """What a cancel writes: the row ends ``cancelled`` at ``moment``, its lease dropped
    (a whole study's runs get the same, ``db.studies``)."""
    return {
        "status": "cancelled",
        "updated_at": moment,
        "finished_at": moment,
        "lease_owner": None,
        "lease_expires_at": None,
    }


def cancel(session: Session, table: Leased, row_id: int, now: datetime | None = None) -> str | None:
    """Cancel unless ended; None, or the terminal status it already had. The holder's next
    ``renew`` fails and it cancels its tasks. Raises NotFoundError for no such row."""
    moment = _now(now)
    stmt = (
        update(table)
        .where(table.id == row_id, table.status.not_in(TERMINAL_RUN_STATUSES))
        .values(cancelled_values(moment))
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) == 1:
        return None
    status = session.execute(select(table.status).where(table.id == row_id)).scalar_one_or_none()
    if status is None:
        label = _label(table)
        raise NotFoundError(f"{label}_id: no {label} {row_id}")
    return str(status)
