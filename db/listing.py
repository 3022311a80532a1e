"""The reads of a listing, in SQLAlchemy Core over ``db.tables``: every run as a snapshot,
and each run's best fitness so far.

``robofarm runs`` answers from these alone, on a ``Connection``, without the ORM (which
``db.models`` and the query modules import); the same functions serve a ``Session`` (the
API, the coordinator), so there is one query for each, not a fast copy beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import TYPE_CHECKING, Any, Final

from sqlalchemy import func, select

from robofarm.db.rows import RunRow
from robofarm.db.tables import RUN_STATUSES, generation_stats, runs

if TYPE_CHECKING:
    from sqlalchemy import Connection
    from sqlalchemy.orm import Session

__all__ = ["RUN_COLUMNS", "best_so_far_of_runs", "list_runs", "run_row"]

RUN_COLUMNS: Final = tuple(runs.c[field.name] for field in fields(RunRow))
"""The columns of a ``RunRow``, in its fields' order."""


def run_row(row: Any) -> RunRow:
    return RunRow(**row._mapping)


def list_runs(
    session: Session | Connection,
    *,
    status: str | None = None,
    study_id: int | None = None,
    limit: int | None = None,
    offset: int = 0,
) -> list[RunRow]:
    """All runs (or those with ``status``, or of one study), oldest first; with ``limit``
    at most that many, after skipping ``offset``."""
    stmt = select(*RUN_COLUMNS).order_by(runs.c.id)
    if status is not None:
        if status not in RUN_STATUSES:
            raise ValueError(f"status: expected one of {', '.join(RUN_STATUSES)}, got {status!r}")
        stmt = stmt.where(runs.c.status == status)
    if study_id is not None:
        stmt = stmt.where(runs.c.study_id == study_id)
    if offset:
        stmt = stmt.offset(offset)
    if limit is not None:
        stmt = stmt.limit(limit)
    return [run_row(row) for row in session.execute(stmt)]


def best_so_far_of_runs(session: Session | Connection, run_ids: Sequence[int]) -> dict[int, float]:
    """Each run's best fitness so far (its last generation's), one query for a whole study;
    a run without a completed generation is absent."""
    if not run_ids:
        return {}
    stmt = (
        select(generation_stats.c.run_id, func.max(generation_stats.c.best_so_far))
        .where(generation_stats.c.run_id.in_(list(run_ids)))
        .group_by(generation_stats.c.run_id)
    )
    return {int(run_id): float(best) for run_id, best in session.execute(stmt)}
