"""Jobs and their tasks: create a job with all its tasks, read them, claim, renew and
release its lease, record task results exactly once, cancel, delete.

The rules are the runs' (``db.runs``, ``db.robots``): the caller owns the transaction; the
lease is one conditional ``UPDATE`` (of two coordinators racing for a job exactly one
wins); a task takes its result only ``WHERE status = 'pending'``, so a retried transaction
or a result delivered twice writes nothing the second time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import Any, Final

from sqlalchemy import delete, func, insert, or_, select, update
from sqlalchemy.orm import Session

from robofarm.db import _leases
from robofarm.db._checks import (
    _float,
    _floats,
    _genome,
    _int,
    _json_object,
    _now,
    _optional_text,
    _owner,
    _run_status,
    _stack_values,
)
from robofarm.db._sql import AnyRow, _rowcount, _utc
from robofarm.db.errors import NotFoundError
from robofarm.db.job_rows import JobProgress, JobRow, JobTaskRow, NewJobTask
from robofarm.db.models import JOB_KINDS, TERMINAL_RUN_STATUSES, Job, JobSample, JobTask, Robot
from robofarm.db.robots import _result_values, _sample_rows
from robofarm.db.rows import RobotResult, SampleRow
from robofarm.db.types import utcnow

__all__ = [
    "cancel_job",
    "claim_job",
    "claimable_jobs",
    "create_job",
    "delete_job",
    "expire_job_lease",
    "get_job",
    "job_progress",
    "job_samples",
    "job_tasks",
    "list_jobs",
    "posthoc_tasks_of_runs",
    "record_job_results",
    "release_job_lease",
    "renew_job_lease",
    "seconds_per_evaluation",
    "set_job_status",
    "set_job_waiting",
]

_JOB_COLUMNS: Final = tuple(getattr(Job, name) for name in JobRow.__slots__)
_TASK_COLUMNS: Final = tuple(getattr(JobTask, name) for name in JobTaskRow.__slots__)


def _job_row(row: AnyRow) -> JobRow:
    return JobRow(**row._mapping)


def _task_row(row: AnyRow) -> JobTaskRow:
    values = dict(row._mapping)
    for key in ("x0", "learned_params"):
        if values[key] is not None:
            values[key] = tuple(values[key])
    return JobTaskRow(**values)


def _task_values(job_id: int, i: int, task: NewJobTask) -> dict[str, Any]:
    if not isinstance(task, NewJobTask):
        raise ValueError(f"tasks[{i}]: expected NewJobTask, got {type(task).__name__}")

    def optional_id(field: str, value: int | None) -> int | None:
        return None if value is None else _int(f"tasks[{i}].{field}", value, minimum=0, bits=32)

    return {
        "job_id": job_id,
        "idx": _int(f"tasks[{i}].idx", task.idx, minimum=0, bits=32),
        "genome": _genome(f"tasks[{i}].genome", task.genome),
        "budget": _int(f"tasks[{i}].budget", task.budget, minimum=1, bits=32),
        "seed": _int(f"tasks[{i}].seed", task.seed, minimum=0),
        "x0": None if task.x0 is None else _floats(f"tasks[{i}].x0", task.x0),
        "source_run_id": optional_id("source_run_id", task.source_run_id),
        "source_robot_id": optional_id("source_robot_id", task.source_robot_id),
        "source_generation": optional_id("source_generation", task.source_generation),
        "fitness_before": None
        if task.fitness_before is None
        else _float(f"tasks[{i}].fitness_before", task.fitness_before),
        "status": "pending",
        "unstable_samples": 0,
    }


def create_job(
    session: Session,
    *,
    kind: str,
    config: Mapping[str, Any],
    seed: int,
    tasks: Sequence[NewJobTask],
    name: str | None = None,
    source_run_id: int | None = None,
    source_study_id: int | None = None,
    stack: Mapping[str, Any] | None = None,
) -> int:
    """Insert a ``queued`` job and every task (``pending``) in the caller's transaction;
    returns the job's id. Task ``idx`` values must be 0 .. len(tasks) - 1, each once: a
    task's place in the job is what its seed was derived from."""
    if kind not in JOB_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(JOB_KINDS)}, got {kind!r}")
    if isinstance(tasks, NewJobTask) or not isinstance(tasks, Sequence) or not tasks:
        raise ValueError("tasks: a job needs a non-empty sequence of NewJobTask")
    values = {
        "kind": kind,
        "name": _optional_text("name", name, max_length=200),
        "config": _json_object("config", config),
        "seed": _int("seed", seed, minimum=0),
        "source_run_id": None
        if source_run_id is None
        else _int("source_run_id", source_run_id, minimum=1, bits=32),
        "source_study_id": None
        if source_study_id is None
        else _int("source_study_id", source_study_id, minimum=1, bits=32),
        "status": "queued",
        **_stack_values(stack),
    }
    rows = [_task_values(0, i, task) for i, task in enumerate(tasks)]
    if sorted(row["idx"] for row in rows) != list(range(len(rows))):
        raise ValueError(f"tasks: idx must be 0 .. {len(rows) - 1}, each once")
    now = utcnow()
    stmt = insert(Job).values(**values, created_at=now, updated_at=now).returning(Job.id)
    job_id = int(session.execute(stmt).scalar_one())
    for row in rows:
        row["job_id"] = job_id
    session.execute(insert(JobTask), rows)
    return job_id


def get_job(session: Session, job_id: int) -> JobRow | None:
    stmt = select(*_JOB_COLUMNS).where(Job.id == _int("job_id", job_id, bits=32))
    row = session.execute(stmt).one_or_none()
    return None if row is None else _job_row(row)


def list_jobs(
    session: Session, *, status: str | None = None, limit: int | None = None, offset: int = 0
) -> list[JobRow]:
    """Every job (or those with ``status``), oldest first, paged like ``list_runs``."""
    stmt = select(*_JOB_COLUMNS).order_by(Job.id)
    if status is not None:
        stmt = stmt.where(Job.status == _run_status(status))
    if offset:
        stmt = stmt.offset(offset)
    if limit is not None:
        stmt = stmt.limit(limit)
    return [_job_row(row) for row in session.execute(stmt)]


def job_tasks(session: Session, job_id: int, *, status: str | None = None) -> list[JobTaskRow]:
    """The job's tasks by ``idx`` (or only those of ``status``)."""
    stmt = select(*_TASK_COLUMNS).where(JobTask.job_id == job_id).order_by(JobTask.idx)
    if status is not None:
        stmt = stmt.where(JobTask.status == status)
    return [_task_row(row) for row in session.execute(stmt)]


def job_samples(session: Session, job_id: int, task_idx: int) -> list[SampleRow]:
    stmt = (
        select(JobSample.idx, JobSample.params, JobSample.fitness, JobSample.zeroed_by)
        .where(JobSample.job_id == job_id, JobSample.task_idx == task_idx)
        .order_by(JobSample.idx)
    )
    return [SampleRow(int(i), tuple(p), float(f), z) for i, p, f, z in session.execute(stmt)]


def job_progress(session: Session, job_ids: Sequence[int]) -> dict[int, JobProgress]:
    """Each job's tasks by status and evaluations done of those planned, one query."""
    if not job_ids:
        return {}
    done = func.sum(func.coalesce(JobTask.evaluations, 0))
    stmt = (
        select(JobTask.job_id, JobTask.status, func.count(), done, func.sum(JobTask.budget))
        .where(JobTask.job_id.in_(list(job_ids)))
        .group_by(JobTask.job_id, JobTask.status)
    )
    counts: dict[int, dict[str, int]] = {}
    for job_id, status, n, evaluations, budget in session.execute(stmt):
        c = counts.setdefault(int(job_id), {"tasks": 0, "evaluations": 0, "budget": 0})
        c[str(status)] = int(n)
        c["tasks"] += int(n)
        c["evaluations"] += int(evaluations or 0)
        c["budget"] += int(budget or 0)
    return {
        job_id: JobProgress(
            tasks=c["tasks"],
            done=c.get("done", 0),
            failed=c.get("failed", 0),
            evaluations=c["evaluations"],
            max_evaluations=c["budget"],
        )
        for job_id, c in counts.items()
    }


def claimable_jobs(session: Session, *, now: datetime | None = None) -> list[JobRow]:
    """Jobs a coordinator could claim now (queued, or running with no live lease)."""
    moment = _utc(_now(now))
    stmt = (
        select(*_JOB_COLUMNS)
        .where(
            Job.status.in_(_leases.CLAIMABLE),
            or_(
                Job.lease_owner.is_(None),
                Job.lease_expires_at.is_(None),
                Job.lease_expires_at <= moment,
            ),
        )
        .order_by(Job.id)
    )
    return [_job_row(row) for row in session.execute(stmt)]


def claim_job(
    session: Session, job_id: int, owner: str, ttl_seconds: float, now: datetime | None = None
) -> bool:
    """Take (or re-take) the job's lease, as ``claim_run``; True iff this caller holds it."""
    return _leases.claim(session, Job, job_id, owner, ttl_seconds, now)


def renew_job_lease(
    session: Session, job_id: int, owner: str, ttl_seconds: float, now: datetime | None = None
) -> bool:
    """Extend ``owner``'s lease; False once the job is not running or not ``owner``'s
    (cancelled, taken over): the coordinator must stop."""
    return _leases.renew(session, Job, job_id, owner, ttl_seconds, now)


def release_job_lease(session: Session, job_id: int, owner: str) -> bool:
    return _leases.release(session, Job, job_id, owner)


def expire_job_lease(session: Session, job_id: int, owner: str) -> bool:
    """Expire ``owner``'s lease on a running job now, if ``owner`` still holds it: the
    caller found the holder dead (``coordinator.takeover.Holder``), and commits."""
    moment = utcnow()
    stmt = (
        update(Job)
        .where(Job.id == job_id, Job.lease_owner == _owner(owner), Job.status == "running")
        .values(lease_expires_at=moment, updated_at=moment)
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def set_job_waiting(session: Session, job_id: int, waiting: str | None) -> None:
    """Say in one line why the job makes no progress now (None: it does again)."""
    note = _optional_text("waiting", waiting)
    session.execute(
        update(Job).where(Job.id == job_id, Job.waiting.is_distinct_from(note)).values(waiting=note)
    )


def set_job_status(session: Session, job_id: int, status: str, *, error: str | None = None) -> None:
    """Set the status (a terminal one sets ``finished_at`` and drops the lease)."""
    value = _run_status(status)
    moment = utcnow()
    values: dict[str, Any] = {
        "status": value,
        "error": _optional_text("error", error),
        "updated_at": moment,
    }
    if value in TERMINAL_RUN_STATUSES:
        values.update(finished_at=moment, lease_owner=None, lease_expires_at=None)
    stmt = (update(Job).where(Job.id == job_id).values(**values)).execution_options(
        synchronize_session=False
    )
    if _rowcount(session.execute(stmt)) != 1:
        raise NotFoundError(f"job_id: no job {job_id}")


def cancel_job(session: Session, job_id: int) -> str | None:
    """Cancel a job unless it has ended; None, or the terminal status it already had. Its
    coordinator's next ``renew_job_lease`` fails and it cancels its tasks."""
    return _leases.cancel(session, Job, job_id)


def delete_job(session: Session, job_id: int) -> bool:
    """Delete a job with its tasks and samples (cascade); its source runs stay."""
    stmt = delete(Job).where(Job.id == job_id).execution_options(synchronize_session=False)
    return _rowcount(session.execute(stmt)) == 1


def record_job_results(
    session: Session, job_id: int, results: Sequence[tuple[int, RobotResult]]
) -> list[bool]:
    """Store (task idx, result) pairs with their samples, each exactly once: a task takes
    its result only while ``pending``; False for one that already had it. Every value is
    checked before anything is written. Raises NotFoundError for a task that is not there."""
    now = utcnow()
    checked = []
    for idx, result in results:
        values = _result_values(result, now)
        samples = [
            {
                "job_id": job_id,
                "task_idx": idx,
                "idx": row["idx"],
                "params": row["params"],
                "fitness": row["fitness"],
                "zeroed_by": row["zeroed_by"],
            }
            for row in _sample_rows(job_id, idx, result)
        ]
        checked.append((idx, values, samples))
    taken: list[bool] = []
    rows: list[dict[str, Any]] = []
    for idx, values, samples in checked:
        stmt = (
            update(JobTask)
            .where(JobTask.job_id == job_id, JobTask.idx == idx, JobTask.status == "pending")
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        fresh = _rowcount(session.execute(stmt)) == 1
        if not fresh:
            there = select(JobTask.status).where(JobTask.job_id == job_id, JobTask.idx == idx)
            if session.execute(there).first() is None:
                raise NotFoundError(f"task idx: no task {idx} in job {job_id}")
        taken.append(fresh)
        if fresh:
            rows.extend(samples)
    if rows:
        session.execute(insert(JobSample), rows)
    return taken


def seconds_per_evaluation(session: Session, run_ids: Sequence[int]) -> float | None:
    """The runs' own measured wall seconds per evaluation (every finished robot's
    ``wall_seconds`` over its ``evaluations``): what a job of their robots will cost per
    evaluation under their physics. None when nothing was measured."""
    if not run_ids:
        return None
    stmt = select(func.sum(Robot.wall_seconds), func.sum(Robot.evaluations)).where(
        Robot.run_id.in_(list(run_ids)),
        Robot.status == "done",
        Robot.wall_seconds.is_not(None),
        Robot.evaluations > 0,
    )
    seconds, evaluations = session.execute(stmt).one()
    if not seconds or not evaluations:
        return None
    return float(seconds) / float(evaluations)


def posthoc_tasks_of_runs(
    session: Session, run_ids: Sequence[int]
) -> dict[int, tuple[JobRow, list[JobTaskRow]]]:
    """For each run, its robots' tasks in the latest (highest id) finished ``posthoc``
    job that holds any: what a report's before-and-after table reads. A run without one
    is absent."""
    if not run_ids:
        return {}
    latest = (
        select(JobTask.source_run_id, func.max(Job.id))
        .join(Job, Job.id == JobTask.job_id)
        .where(
            Job.kind == "posthoc",
            Job.status == "finished",
            JobTask.source_run_id.in_(list(run_ids)),
        )
        .group_by(JobTask.source_run_id)
    )
    found: dict[int, tuple[JobRow, list[JobTaskRow]]] = {}
    for run_id, job_id in session.execute(latest).all():
        job = get_job(session, int(job_id))
        if run_id is None or job is None:
            continue
        stmt = (
            select(*_TASK_COLUMNS)
            .where(JobTask.job_id == job.id, JobTask.source_run_id == run_id)
            .order_by(JobTask.idx)
        )
        found[int(run_id)] = (job, [_task_row(row) for row in session.execute(stmt)])
    return found
