"""Statement helpers shared by the query modules: matched-row counts, chunked ``IN``
lists, typed timestamp literals, the run lookup, and the robot columns and converter that
``robots``, ``generations`` and ``reads`` all select into ``RobotRow`` snapshots.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from datetime import datetime
from typing import Any, Final, TypeAlias, TypeVar, cast

from sqlalchemy import ColumnElement, CursorResult, Result, Row, literal, select
from sqlalchemy.orm import InstrumentedAttribute, Session

from robofarm.db.errors import NotFoundError
from robofarm.db.models import Robot, Run
from robofarm.db.rows import RobotRow
from robofarm.db.types import UTCDateTime

_CHUNK: Final = 500
"""Ids per ``IN (...)`` list: far below SQLite's and PostgreSQL's parameter limits."""

_ROBOT_COLUMNS: Final = (
    Robot.run_id,
    Robot.robot_id,
    Robot.parent_id,
    Robot.generation,
    Robot.genome,
    Robot.status,
    Robot.fitness,
    Robot.learned_params,
    Robot.evaluations,
    Robot.unstable_samples,
    Robot.error,
    Robot.simulation_seconds,
    Robot.optimizer_seconds,
    Robot.wall_seconds,
    Robot.node,
    Robot.created_at,
    Robot.finished_at,
    Robot.fingerprint,
)

T = TypeVar("T")
AnyRow: TypeAlias = Row[*tuple[Any, ...]]


def _rowcount(result: Result[Any]) -> int:
    """Rows matched by an UPDATE/DELETE (``Session.execute`` is typed as a plain Result)."""
    return cast(CursorResult[Any], result).rowcount


def _chunks(items: Sequence[T], size: int = _CHUNK) -> Iterator[Sequence[T]]:
    for start in range(0, len(items), size):
        yield items[start : start + size]


def _utc(now: datetime) -> ColumnElement[datetime]:
    """A timestamp literal typed as the columns are, so it is converted the same way."""
    return literal(now, type_=UTCDateTime())


def _robot_row(row: AnyRow) -> RobotRow:
    values = dict(row._mapping)
    params = values["learned_params"]
    values["learned_params"] = None if params is None else tuple(float(p) for p in params)
    return RobotRow(**values)


def _require_run(session: Session, run_id: int, *, lock: bool = False) -> int:
    """The run's last completed generation, optionally row-locked (PostgreSQL; SQLite
    serialises writers anyway) so a read-then-write sequence is not interleaved."""
    stmt = select(Run.generation).where(Run.id == run_id)
    if lock:
        stmt = stmt.with_for_update()
    generation = session.execute(stmt).scalar_one_or_none()
    if generation is None:
        raise NotFoundError(f"run_id: no run {run_id}")
    return int(generation)


def _rows_by_id(
    session: Session,
    run_id: int,
    robot_ids: Sequence[int],
    columns: Sequence[InstrumentedAttribute[Any]],
) -> dict[int, tuple[Any, ...]]:
    """Rows ``(robot_id, *columns)`` of the given robots that exist, by robot_id."""
    found: dict[int, tuple[Any, ...]] = {}
    for chunk in _chunks(robot_ids):
        stmt = select(Robot.robot_id, *columns).where(
            Robot.run_id == run_id, Robot.robot_id.in_(chunk)
        )
        for row in session.execute(stmt):
            found[row[0]] = tuple(row)
    return found
