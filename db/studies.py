"""Studies: create one with all its runs, list and read them, cancel all their runs.

The caller owns the transaction (see ``robofarm.db``); ``create_study`` writes the study
and every run in the caller's one transaction, so a refused run (a bad value) leaves no
study and no run once the caller rolls back, and a committed study always has every run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from sqlalchemy import delete, insert, select, update
from sqlalchemy.orm import Session

from robofarm.db._checks import _int, _json_object, _text
from robofarm.db._leases import cancelled_values
from robofarm.db._sql import AnyRow, _rowcount
from robofarm.db.errors import NotFoundError
from robofarm.db.models import TERMINAL_RUN_STATUSES, Run, Study
from robofarm.db.rows import StudyRow
from robofarm.db.runs import create_run
from robofarm.db.types import utcnow

__all__ = [
    "NewStudyRun",
    "cancel_study",
    "create_study",
    "delete_study",
    "get_study",
    "list_studies",
]

_STUDY_COLUMNS: Final = (Study.id, Study.name, Study.design, Study.created_at)


@dataclass(frozen=True, slots=True, kw_only=True)
class NewStudyRun:
    """One run of a study to create: its validated config dump, seed and condition."""

    config: Mapping[str, Any]
    seed: int
    condition: str


def _study_row(row: AnyRow) -> StudyRow:
    return StudyRow(**row._mapping)


def create_study(
    session: Session,
    *,
    name: str,
    design: Mapping[str, Any],
    runs: Sequence[NewStudyRun],
    stack: Mapping[str, Any] | None = None,
) -> tuple[int, list[int]]:
    """Insert a study and its ``queued`` runs; returns the study's id and the runs' ids in
    ``runs`` order. Each run is named ``{name} seed {seed}`` (its condition has a column)
    and records ``stack``, the software that will simulate it (``db.create_run``)."""
    if not runs:
        raise ValueError("runs: a study needs at least one run")
    values = {"name": _text("name", name, max_length=200), "design": _json_object("design", design)}
    stmt = insert(Study).values(**values, created_at=utcnow()).returning(Study.id)
    study_id = int(session.execute(stmt).scalar_one())
    run_ids = [
        create_run(
            session,
            config=run.config,
            seed=run.seed,
            name=f"{name} seed {run.seed}"[:200],
            study_id=study_id,
            condition=run.condition,
            stack=stack,
        )
        for run in runs
    ]
    return study_id, run_ids


def get_study(session: Session, study_id: int) -> StudyRow | None:
    stmt = select(*_STUDY_COLUMNS).where(Study.id == _int("study_id", study_id, bits=32))
    row = session.execute(stmt).one_or_none()
    return None if row is None else _study_row(row)


def list_studies(session: Session) -> list[StudyRow]:
    """Every study, oldest first."""
    return [_study_row(row) for row in session.execute(select(*_STUDY_COLUMNS).order_by(Study.id))]


def cancel_study(session: Session, study_id: int) -> list[int]:
    """Cancel every run of the study that has not ended; returns their ids. Each run's
    coordinator notices at its next lease renewal, as for ``cancel_run``. Raises
    NotFoundError for no study."""
    if get_study(session, study_id) is None:
        raise NotFoundError(f"study_id: no study {study_id}")
    live = select(Run.id).where(Run.study_id == study_id, Run.status.not_in(TERMINAL_RUN_STATUSES))
    ids = [int(run_id) for run_id in session.execute(live.order_by(Run.id)).scalars()]
    if ids:
        now = utcnow()
        session.execute(
            update(Run)
            .where(Run.id.in_(ids), Run.status.not_in(TERMINAL_RUN_STATUSES))
            .values(cancelled_values(now))
            .execution_options(synchronize_session=False)
        )
    return ids


def delete_study(session: Session, study_id: int) -> bool:
    """Delete the study row; its runs stay, as runs of no study. False for no study."""
    session.execute(
        update(Run)
        .where(Run.study_id == study_id)
        .values(study_id=None)
        .execution_options(synchronize_session=False)
    )
    stmt = delete(Study).where(Study.id == study_id).execution_options(synchronize_session=False)
    return _rowcount(session.execute(stmt)) == 1
