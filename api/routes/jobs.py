"""``/jobs``: make a post-hoc job (rows only, every task in one transaction), list the
jobs with their progress, read one, cancel one.

As ``POST /runs`` and ``POST /studies``, making a job only writes it ``queued``; it is
driven by ``robofarm job resume ID`` (or ``robofarm posthoc`` itself) on the same farm.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status
from fastapi.exceptions import RequestValidationError
from sqlalchemy.orm import Session

from robofarm import db
from robofarm.api.deps import MAX_ID, SessionDep
from robofarm.api.job_schemas import JobCost, JobCreate, JobPublic
from robofarm.experiments.posthoc import (
    YES_ABOVE_CPU_HOURS,
    PosthocRequest,
    plan_posthoc,
    write_posthoc,
)

router = APIRouter(prefix="/jobs", tags=["jobs"])

JobId = Annotated[int, Path(gt=0, le=MAX_ID, description="the job's id")]
NO_JOB: dict[int | str, dict[str, Any]] = {404: {"description": "no job with this id"}}
_FIELDS = ("runs", "study", "generation", "samples", "seed")


def _invalid(field: str, message: str) -> RequestValidationError:
    return RequestValidationError([{"type": "value_error", "loc": ("body", field), "msg": message}])


def _public(
    job: db.JobRow, progress: db.JobProgress | None, cost: JobCost | None = None
) -> JobPublic:
    p = progress or db.JobProgress(tasks=0, done=0, failed=0, evaluations=0, max_evaluations=0)
    return JobPublic(
        id=job.id,
        kind=job.kind,
        name=job.name,
        status=job.status,  # type: ignore[arg-type]
        config=job.config,
        seed=job.seed,
        created_at=job.created_at,
        started_at=job.started_at,
        finished_at=job.finished_at,
        error=job.error,
        source_run_id=job.source_run_id,
        source_study_id=job.source_study_id,
        tasks=p.tasks,
        tasks_done=p.done,
        tasks_failed=p.failed,
        evaluations=p.evaluations,
        max_evaluations=p.max_evaluations,
        fraction_done=p.fraction_done,
        cost=cost,
    )


def _job_or_404(session: Session, job_id: int) -> db.JobRow:
    job = db.get_job(session, job_id)
    if job is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"job {job_id}: no such job")
    return job


def _one(session: Session, job: db.JobRow, cost: JobCost | None = None) -> JobPublic:
    return _public(job, db.job_progress(session, [job.id]).get(job.id), cost)


@router.post("", status_code=status.HTTP_201_CREATED)
def create_job(body: JobCreate, session: SessionDep) -> JobPublic:
    """Plan the job from the database and write it with every task. Bad input is a 422
    naming the field (a run that is not there is ``runs``); so is a job above the cost
    threshold without ``confirm``, whose message says the cost."""
    try:
        request = PosthocRequest(
            runs=tuple(body.runs),
            study=body.study,
            generation=None if body.generation == "last" else int(body.generation),
            samples=body.samples,
            seed=body.seed,
            name=body.name,
        )
        plan = plan_posthoc(session, request)
    except ValueError as error:
        field = str(error).split(":", 1)[0]
        raise _invalid(field if field in _FIELDS else "body", str(error)) from None
    if plan.needs_yes and not body.confirm:
        raise _invalid(
            "confirm",
            f"{plan.cost_line()}; above the {YES_ABOVE_CPU_HOURS:g} CPU-hour threshold: "
            "send confirm: true to make it",
        )
    job_id = write_posthoc(session, plan)
    session.commit()
    cost = JobCost(
        evaluations=plan.evaluations,
        seconds_per_evaluation=plan.seconds_per_evaluation,
        cpu_hours=plan.cpu_hours,
    )
    return _one(session, _job_or_404(session, job_id), cost)


@router.get("")
def list_jobs(session: SessionDep) -> list[JobPublic]:
    """Every job, oldest first, with its progress."""
    jobs = db.list_jobs(session)
    progress = db.job_progress(session, [job.id for job in jobs])
    return [_public(job, progress.get(job.id)) for job in jobs]


@router.get("/{job_id}", responses=NO_JOB)
def get_job(job_id: JobId, session: SessionDep) -> JobPublic:
    """The job's config and progress."""
    return _one(session, _job_or_404(session, job_id))


@router.post("/{job_id}/cancel", responses=NO_JOB)
def cancel_job(job_id: JobId, session: SessionDep) -> JobPublic:
    """Cancel the job unless it has ended; its coordinator stops and cancels its tasks."""
    job = _job_or_404(session, job_id)
    db.cancel_job(session, job.id)
    session.commit()
    return _one(session, _job_or_404(session, job.id))
