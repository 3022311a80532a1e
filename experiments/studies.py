"""A study in the database: creating it with all its runs, and how far each condition got.

Shared by ``robofarm study`` and the API's ``/studies``, so both create the same rows and
show the same figures. Imports the database layer and the design, never Ray or MuJoCo:
queueing a study is writing rows, which a coordinator drives later.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal

from sqlalchemy.orm import Session

from robofarm import db
from robofarm.coordinator.config import RunConfig
from robofarm.experiments.design import StudyDesign, design_of
from robofarm.worker.stack import current_without_mujoco

__all__ = [
    "ConditionProgress",
    "RunBrief",
    "StudyProgress",
    "StudyStatus",
    "create_study",
    "study_progress",
]


StudyStatus = Literal["queued", "running", "finished", "ended"]


def create_study(sessions: db.SessionFactory, design: StudyDesign) -> tuple[int, list[int]]:
    """Write the study and every run in one transaction: all of them, or (on any error)
    none. The design's runs are validated before the database is touched."""
    runs = [
        db.NewStudyRun(
            config=run.config.model_dump(mode="json"), seed=run.seed, condition=run.condition.label
        )
        for run in design.runs()
    ]
    with sessions() as session:
        ids = db.create_study(
            session,
            name=design.name,
            design=design.to_json(),
            runs=runs,
            stack=current_without_mujoco().as_dict(),
        )
        session.commit()
    return ids


@dataclass(frozen=True, slots=True, kw_only=True)
class RunBrief:
    """One run of a study as its progress shows it."""

    id: int
    seed: int
    status: str
    generation: int
    last_generation: int
    evaluations: int
    max_evaluations: int
    best_so_far: float | None


@dataclass(frozen=True, slots=True, kw_only=True)
class ConditionProgress:
    label: str
    levels: dict[str, Any]
    runs: list[RunBrief]

    @property
    def evaluations(self) -> int:
        return sum(run.evaluations for run in self.runs)

    @property
    def max_evaluations(self) -> int:
        return sum(run.max_evaluations for run in self.runs)

    @property
    def finished(self) -> int:
        return sum(run.status == "finished" for run in self.runs)


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyProgress:
    """A study's progress: each condition's runs, the whole study's share of its
    evaluations done, and the time left at the rate it has gone since its first run
    started (None before any evaluation or once nothing is left to run)."""

    id: int
    name: str
    design: dict[str, Any]
    created_at: datetime
    status: StudyStatus
    conditions: list[ConditionProgress]
    fraction_done: float
    eta_seconds: float | None


def _status(statuses: list[str]) -> StudyStatus:
    """``running`` while a run is driven, ``queued`` while runs wait and none is driven,
    else ``finished`` when every run finished, else ``ended`` (some failed or cancelled)."""
    if "running" in statuses:
        return "running"
    if "queued" in statuses:
        return "queued"
    return "finished" if all(status == "finished" for status in statuses) else "ended"


def study_progress(
    session: Session, study: db.StudyRow, *, now: datetime | None = None
) -> StudyProgress:
    runs = db.list_runs(session, study_id=study.id)
    best = db.best_so_far_of_runs(session, [run.id for run in runs])
    by_condition: dict[str, list[RunBrief]] = {}
    remaining = 0
    done = 0
    for run in runs:
        config = RunConfig.model_validate(run.config)
        last = config.last_generation
        total = config.evaluations_after(last)
        by_condition.setdefault(run.condition or "", []).append(
            RunBrief(
                id=run.id,
                seed=run.seed,
                status=run.status,
                generation=run.generation,
                last_generation=last,
                evaluations=run.evaluations,
                max_evaluations=total,
                best_so_far=best.get(run.id),
            )
        )
        done += run.evaluations
        if run.status not in db.TERMINAL_RUN_STATUSES:
            remaining += max(total - run.evaluations, 0)
    design = design_of(study.design)
    conditions = [
        ConditionProgress(
            label=condition.label,
            levels=condition.levels,
            runs=by_condition.pop(condition.label, []),
        )
        for condition in design.conditions
    ]
    total_all = sum(c.max_evaluations for c in conditions) + sum(
        brief.max_evaluations for briefs in by_condition.values() for brief in briefs
    )
    started = [run.started_at for run in runs if run.started_at is not None]
    moment = now or datetime.now(UTC)
    eta: float | None = None
    if started and done > 0 and remaining > 0:
        elapsed = (moment - min(started)).total_seconds()
        if elapsed > 0:
            eta = remaining / (done / elapsed)
    return StudyProgress(
        id=study.id,
        name=study.name,
        design=study.design,
        created_at=study.created_at,
        status=_status([run.status for run in runs]),
        conditions=conditions,
        fraction_done=min(done / total_all, 1.0) if total_all else 0.0,
        eta_seconds=eta,
    )
