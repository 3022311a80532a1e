"""Driving one job from the database: claim it, dispatch its pending tasks, record each
result, resume after a kill.

A job is a run without evolution: its tasks are fixed when it is made (``db.create_job``),
each with its own seed, so there is nothing to rebuild. A coordinator claims the job
under a lease (renewed in the background, as ``runner``'s), dispatches every task still
``pending`` through the same ``Dispatcher`` as runs (so a job shares the farm), and records
each result the moment it arrives, exactly once. Killed at any point, it is replaced by
one that dispatches only what has no result; every task's samples depend only on its
genome, x0, budget and seed, so the finished job is identical to one never interrupted.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from typing import TypeVar

from sqlalchemy.orm import Session

from robofarm import db
from robofarm.coordinator.dispatch import Dispatcher, RayDispatcher
from robofarm.coordinator.errors import CoordinatorStopped, LeaseError, RunCancelled, RunFailed
from robofarm.coordinator.physics import PhysicsGate
from robofarm.coordinator.runner import Heartbeat, _row, default_owner
from robofarm.worker.stack import Stack
from robofarm.worker.task import TaskRequest, TaskResult

__all__ = ["JobCoordinator", "JobStatus", "task_requests"]

T = TypeVar("T")
log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True)
class JobStatus:
    """What a progress bar shows while a job goes on (the whole job, resumes included)."""

    job_id: int
    tasks_done: int
    tasks_total: int
    evaluations: int
    max_evaluations: int


def task_requests(job: db.JobRow, tasks: list[db.JobTaskRow]) -> list[TaskRequest]:
    """The farm's requests for ``tasks``: ``robot_id`` carries the task's ``idx`` back; a
    budget study's ``patience`` (its config's) stops each task's learning early."""
    config = job.config
    patience = config.get("patience")
    return [
        TaskRequest(
            robot_id=task.idx,
            genome=task.genome,
            physics=str(config["physics"]),
            duration=float(config["duration"]),
            terrain=str(config.get("terrain", "rough")),
            learning_budget=task.budget,
            seed=task.seed,
            x0=task.x0,
            patience=None if patience is None else int(patience),
            fingerprint=job.fingerprint,
        )
        for task in tasks
    ]


class JobCoordinator:
    """Drives jobs to their end over ``dispatcher``; ``stop``, once set, ends ``run`` early
    with ``CoordinatorStopped``, the results back kept and the lease released."""

    def __init__(
        self,
        *,
        sessions: db.SessionFactory,
        dispatcher: Dispatcher,
        owner: str | None = None,
        lease_ttl: float = 60.0,
        progress: Callable[[JobStatus], None] | None = None,
        stop: threading.Event | None = None,
    ) -> None:
        if lease_ttl <= 0:
            raise ValueError(f"lease_ttl: must be > 0 s, got {lease_ttl}")
        self.sessions = sessions
        self.dispatcher = dispatcher
        self.owner = owner or default_owner()
        self.lease_ttl = lease_ttl
        self.patience = db.patience_for(lease_ttl)
        self.progress = progress
        self.stop = stop

    def _tx(self, fn: Callable[[Session], T]) -> T:
        def attempt() -> T:
            with self.sessions() as session:
                out = fn(session)
                session.commit()
                return out

        return db.with_retries(attempt, patience=self.patience)

    def run(self, job_id: int) -> db.JobProgress:
        """Drive ``job_id`` to its end (or resume it); returns its final progress."""
        claimed = self._tx(lambda s: db.claim_job(s, job_id, self.owner, self.lease_ttl))
        job = self._tx(lambda s: db.get_job(s, job_id))
        if job is None:
            raise LeaseError(f"job {job_id}: no such job in this database")
        if not claimed:
            if job.status in db.TERMINAL_RUN_STATUSES:
                raise LeaseError(f"job {job_id}: is {job.status}, nothing to resume")
            raise LeaseError(f"job {job_id}: driven by {job.lease_owner or 'another coordinator'}")
        try:
            with Heartbeat(
                self._renew(job_id), self.lease_ttl, self.stop, name="job-heartbeat"
            ) as heartbeat:
                self._drive(job, heartbeat)
            progress = self._progress(job_id)
            if progress.failed == progress.tasks:
                reason = "not one of its tasks could be evaluated"
                self._tx(lambda s: db.set_job_status(s, job_id, "failed", error=reason))
                raise RunFailed(f"job {job_id}: failed: {reason}")
            self._tx(lambda s: db.set_job_status(s, job_id, "finished"))
            return progress
        finally:
            self._tx(lambda s: db.release_job_lease(s, job_id, self.owner))

    def _renew(self, job_id: int) -> Callable[[], bool]:
        def renew() -> bool:
            return self._tx(lambda s: db.renew_job_lease(s, job_id, self.owner, self.lease_ttl))

        return renew

    def _progress(self, job_id: int) -> db.JobProgress:
        found = self._tx(lambda s: db.job_progress(s, [job_id]))
        return found[job_id]

    def _report(self, job_id: int, progress: db.JobProgress) -> None:
        if self.progress is not None:
            self.progress(
                JobStatus(
                    job_id=job_id,
                    tasks_done=progress.done + progress.failed,
                    tasks_total=progress.tasks,
                    evaluations=progress.evaluations,
                    max_evaluations=progress.max_evaluations,
                )
            )

    def _drive(self, job: db.JobRow, heartbeat: Heartbeat) -> None:
        pending = self._tx(lambda s: db.job_tasks(s, job.id, status="pending"))
        progress = self._progress(job.id)
        self._report(job.id, progress)
        done, failed, evaluations = progress.done, progress.failed, progress.evaluations
        for result in self._dispatch(job, task_requests(job, pending), heartbeat.halt):
            pair = [(result.robot_id, _row(result))]
            # Written once whoever holds the job now: idempotent.
            self._tx(partial(db.record_job_results, job_id=job.id, results=pair))
            if heartbeat.halt.is_set():
                break
            failed += result.failed
            done += not result.failed
            evaluations += result.evaluations
            self._report(
                job.id,
                db.JobProgress(
                    tasks=progress.tasks,
                    done=done,
                    failed=failed,
                    evaluations=evaluations,
                    max_evaluations=progress.max_evaluations,
                ),
            )
        if heartbeat.halt.is_set():
            self._stop_for(job.id, lost=heartbeat.lost.is_set())

    def _dispatch(
        self, job: db.JobRow, requests: list[TaskRequest], halt: threading.Event
    ) -> Iterator[TaskResult]:
        """On a farm, the job's tasks go only to nodes with its physics (as a run's)."""
        if not isinstance(self.dispatcher, RayDispatcher) or job.stack is None:
            return self.dispatcher.run(requests, stop=halt)
        job_id = job.id

        def note(waiting: str | None) -> None:
            self._tx(lambda s: db.set_job_waiting(s, job_id, waiting))

        gate = PhysicsGate(
            fingerprint=str(job.fingerprint),
            parts=Stack.from_dict(job.stack).physics_parts(),
            note=note,
        )
        return self.dispatcher.run(requests, stop=halt, gate=gate)

    def _stop_for(self, job_id: int, *, lost: bool) -> None:
        job = self._tx(lambda s: db.get_job(s, job_id))
        if job is not None and job.status == "cancelled":
            raise RunCancelled(f"job {job_id}: cancelled; its tasks were cancelled too")
        if lost:
            raise LeaseError(f"job {job_id}: lease lost to another coordinator")
        raise CoordinatorStopped(
            f"job {job_id}: this coordinator was stopped; the job is left to be resumed"
        )
