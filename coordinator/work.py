"""What a long-lived coordinator (``robofarm coordinator``, ``robofarm serve``) claims: runs
and jobs (``robofarm posthoc``, ``POST /jobs``), each driven to its end by the coordinator
of its kind on the same farm.

A job queued through the API is driven like a run queued there, by whichever coordinator
claims it first; ``robofarm job resume`` drives one in the foreground instead. Runs come
before jobs: a job's tasks are one batch, a run's are its next generation.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Literal

from robofarm import db
from robofarm.coordinator.concurrency import tasks_per_generation
from robofarm.coordinator.dispatch import Dispatcher
from robofarm.coordinator.errors import CoordinatorStopped, LeaseError
from robofarm.coordinator.jobs import JobCoordinator, JobStatus
from robofarm.coordinator.stopping import received


@dataclass(frozen=True, slots=True, kw_only=True)
class Work:
    """A run or a job a coordinator could claim; ``tasks`` are those it sends at once."""

    kind: Literal["run", "job"]
    id: int
    tasks: int
    claiming: str
    """The line logged when it is claimed."""
    fingerprint: str | None = None
    """Its physics (None: recorded before stacks were, evaluated anywhere)."""

    @property
    def key(self) -> tuple[str, int]:
        return (self.kind, self.id)


def claimable_work(sessions: db.SessionFactory, run_ids: Collection[int] | None) -> list[Work]:
    """The claimable runs, oldest first (only ``run_ids`` if given), then, unless limited
    to those runs, the claimable jobs."""
    with sessions() as session:
        runs = [r for r in db.claimable_runs(session) if run_ids is None or r.id in run_ids]
        jobs = db.claimable_jobs(session) if run_ids is None else []
        progress = db.job_progress(session, [j.id for j in jobs]) if jobs else {}
    work = [
        Work(
            kind="run",
            id=r.id,
            tasks=tasks_per_generation(r.config),
            claiming=f"run {r.id}: claiming ({r.status}, generation {r.generation})",
            fingerprint=r.fingerprint,
        )
        for r in runs
    ]
    for job in jobs:
        p = progress[job.id]
        left = max(1, p.tasks - p.done - p.failed)
        work.append(
            Work(
                kind="job",
                id=job.id,
                tasks=left,
                claiming=f"job {job.id}: claiming ({job.status}, {left} of {p.tasks} tasks left)",
                fingerprint=job.fingerprint,
            )
        )
    return work


def evaluable_here(
    work: Sequence[Work],
    fingerprint: str,
    skipped: set[tuple[str, int]],
    log: Callable[[str], None],
) -> list[Work]:
    """The work a coordinator that evaluates in its own process can take: of its own
    physics, or recorded before stacks were. The rest is left for a farm node with its
    physics (claiming it here would only fail, again and again), said once each."""
    taken = []
    for item in work:
        if item.fingerprint is None or item.fingerprint == fingerprint:
            taken.append(item)
        elif item.key not in skipped:
            skipped.add(item.key)
            log(
                f"{item.kind} {item.id}: recorded under physics {item.fingerprint}, this "
                f"process evaluates under {fingerprint}: left for a farm node with its physics"
            )
    return taken


class JobLog:
    """A log line at each tenth of a job's tasks, for a coordinator that drives it among
    runs (its bars are the runs')."""

    def __init__(self, log: Callable[[str], None]) -> None:
        self._log = log
        self._shown = -1

    def __call__(self, status: JobStatus) -> None:
        if status.tasks_total <= 0:
            return
        tenth = status.tasks_done * 10 // status.tasks_total
        if tenth > self._shown:
            if self._shown >= 0:
                self._log(
                    f"job {status.job_id}: {status.tasks_done:,}/{status.tasks_total:,} tasks, "
                    f"{status.evaluations:,}/{status.max_evaluations:,} evaluations"
                )
            self._shown = tenth


def drive_job(
    sessions: db.SessionFactory,
    job_id: int,
    *,
    dispatcher: Dispatcher,
    lease_ttl: float,
    stop: threading.Event | None,
    log: Callable[[str], None],
) -> bool:
    """Drive one claimable job to its end; False if another coordinator has it, it was
    cancelled or failed, or ``stop`` ended it (each logged, none an error here)."""
    try:
        progress = JobCoordinator(
            sessions=sessions,
            dispatcher=dispatcher,
            lease_ttl=lease_ttl,
            stop=stop,
            progress=JobLog(log),
        ).run(job_id)
    except CoordinatorStopped as error:
        if received() is None:
            log(str(error))
        return False
    except LeaseError as error:  # taken by another coordinator, cancelled, failed
        log(str(error))
        return False
    log(
        f"job {job_id}: finished, {progress.done:,} tasks done, {progress.failed:,} failed, "
        f"{progress.evaluations:,} evaluations"
    )
    return True
