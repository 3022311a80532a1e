"""Runs and their leases: create, read, claim, renew and release, set the status,
cancel, delete. The caller owns the transaction (see ``robofarm.db``): commit right after
``claim_run`` or ``renew_lease``, whose single conditional ``UPDATE`` keeps the run's row
locked until then.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import Any, Final

from sqlalchemy import delete, func, insert, or_, select, update
from sqlalchemy.orm import Session

from robofarm.db import _leases
from robofarm.db._checks import (
    _int,
    _json_object,
    _now,
    _optional_text,
    _run_status,
    _stack_values,
)
from robofarm.db._sql import _rowcount, _utc
from robofarm.db.errors import NotFoundError
from robofarm.db.listing import RUN_COLUMNS, run_row
from robofarm.db.models import TERMINAL_RUN_STATUSES, Run
from robofarm.db.rows import RunRow
from robofarm.db.types import utcnow

__all__ = [
    "cancel_run",
    "claim_run",
    "claimable_runs",
    "create_run",
    "delete_run",
    "get_run",
    "release_lease",
    "renew_lease",
    "set_run_status",
    "set_run_waiting",
]


_RUN_COLUMNS: Final = RUN_COLUMNS
_run_row = run_row


def create_run(
    session: Session,
    *,
    config: Mapping[str, Any],
    seed: int,
    name: str | None = None,
    study_id: int | None = None,
    condition: str | None = None,
    stack: Mapping[str, Any] | None = None,
) -> int:
    """Insert a ``queued`` run and return its id (assigned by the database); a study's run
    names its study and condition (``db.create_study`` makes them all at once). ``stack``
    is the software that will simulate it (``worker.stack.Stack.as_dict``, with its
    ``fingerprint``); None records it as unknown (tests and benchmarks)."""
    values = {
        **_stack_values(stack),
        "study_id": None if study_id is None else _int("study_id", study_id, minimum=1),
        "condition": _optional_text("condition", condition, max_length=200),
        "config": _json_object("config", config),
        "seed": _int("seed", seed),
        "name": _optional_text("name", name, max_length=200),
        "status": "queued",
        "generation": -1,
        "evaluations": 0,
    }
    now = utcnow()
    stmt = insert(Run).values(**values, created_at=now, updated_at=now).returning(Run.id)
    return int(session.execute(stmt).scalar_one())


def set_run_waiting(session: Session, run_id: int, waiting: str | None) -> None:
    """Say in one line why the run makes no progress now (None: it does again)."""
    note = _optional_text("waiting", waiting)
    session.execute(
        update(Run).where(Run.id == run_id, Run.waiting.is_distinct_from(note)).values(waiting=note)
    )


def get_run(session: Session, run_id: int) -> RunRow | None:
    row = session.execute(select(*_RUN_COLUMNS).where(Run.id == run_id)).one_or_none()
    return None if row is None else _run_row(row)


def count_runs(session: Session, *, status: str | None = None) -> int:
    """How many runs there are (or with ``status``)."""
    stmt = select(func.count()).select_from(Run)
    if status is not None:
        stmt = stmt.where(Run.status == _run_status(status))
    return int(session.execute(stmt).scalar_one())


def claimable_runs(session: Session, *, now: datetime | None = None) -> list[RunRow]:
    """Runs a coordinator could claim now: queued or running with no live lease (a
    coordinator died), oldest first."""
    moment = _now(now)
    stmt = (
        select(*_RUN_COLUMNS)
        .where(
            Run.status.in_(_leases.CLAIMABLE),
            or_(
                Run.lease_owner.is_(None),
                Run.lease_expires_at.is_(None),
                Run.lease_expires_at <= _utc(moment),
            ),
        )
        .order_by(Run.id)
    )
    return [_run_row(row) for row in session.execute(stmt)]


def claim_run(
    session: Session,
    run_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Take (or re-take) the lease on a run; True iff this caller now holds it.

    Succeeds iff the run exists, is queued or running, and its lease is free, expired, or
    already ``owner``'s; then the run is ``running`` (``started_at`` set the first time) and
    leased to ``owner`` until ``now + ttl_seconds``. One conditional UPDATE, so of two
    coordinators racing for a run exactly one wins, on SQLite and PostgreSQL alike.
    Commit promptly: the row stays locked until then.
    """
    return _leases.claim(session, Run, run_id, owner, ttl_seconds, now)


def renew_lease(
    session: Session,
    run_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Extend ``owner``'s lease to ``now + ttl_seconds``; False if it is not ``owner``'s any
    more (taken over after expiring, released) or the run is no longer ``running`` (e.g.
    cancelled through the API): either way the coordinator must stop. An expired lease
    that nobody took over is renewed."""
    return _leases.renew(session, Run, run_id, owner, ttl_seconds, now)


def release_lease(session: Session, run_id: int, owner: str) -> bool:
    """Give up ``owner``'s lease (the status is left alone, so a still-running run can be
    claimed at once by another coordinator). False if ``owner`` did not hold it."""
    return _leases.release(session, Run, run_id, owner)


def set_run_status(
    session: Session,
    run_id: int,
    status: str,
    *,
    error: str | None = None,
    now: datetime | None = None,
) -> None:
    """Set a run's status and error text (None clears it).

    A terminal status (finished, failed, cancelled) sets ``finished_at`` and drops the
    lease, so the run cannot be claimed again; a non-terminal one clears ``finished_at``
    (re-queueing a failed run). Setting ``cancelled`` on a running run makes its
    coordinator's next ``renew_lease`` return False.
    """
    value = _run_status(status)
    moment = _now(now)
    values: dict[str, Any] = {
        "status": value,
        "error": _optional_text("error", error),
        "updated_at": moment,
    }
    if value in TERMINAL_RUN_STATUSES:
        values.update(finished_at=moment, lease_owner=None, lease_expires_at=None, waiting=None)
    else:
        values["finished_at"] = None
    stmt = (
        update(Run)
        .where(Run.id == run_id)
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) != 1:
        raise NotFoundError(f"run_id: no run {run_id}")


def cancel_run(session: Session, run_id: int, *, now: datetime | None = None) -> str | None:
    """Cancel a run unless it has ended; returns None, or the terminal status it already had.

    One conditional UPDATE, so a coordinator finishing the run at the same moment is never
    overwritten, on SQLite as on PostgreSQL. Its coordinator's next ``renew_lease`` fails
    and it cancels its tasks. Raises NotFoundError for no run.
    """
    return _leases.cancel(session, Run, run_id, now)


def delete_run(session: Session, run_id: int) -> bool:
    """Delete a run and (by ``ON DELETE CASCADE``) all its robots, samples, population and
    statistics. False if there was no such run."""
    stmt = delete(Run).where(Run.id == run_id).execution_options(synchronize_session=False)
    return _rowcount(session.execute(stmt)) == 1
