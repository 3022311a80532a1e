"""The coordinator of one Slurm allocation (``robofarm slurm-drive``, run by the batch
script ``coordinator.slurm`` writes): wait for the job's Ray nodes, say which joined, drive
the work to its end or to the job's stop, and tell the script whether to requeue.

Requeueing is earned: a job that stopped with work left requeues only if it recorded at
least one evaluation, so a job whose time limit is too short to reach its first robot (or
whose nodes never join) ends with a line saying so instead of requeueing without end.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from robofarm import db
from robofarm.coordinator.driving import ShownProgress, make_dispatcher, serve_runs
from robofarm.coordinator.node import wait_for_port
from robofarm.coordinator.slurm import REQUEUE
from robofarm.coordinator.stopping import Stopped, received, stop_on_signals
from robofarm.coordinator.takeover import release_own_leases
from robofarm.worker.stack import LABEL_PREFIX

__all__ = ["Backlog", "backlog", "drive_allocation", "joined_nodes"]

DONE = 0
FAILED = 1
STOP_GRACE = 10.0
"""Seconds a stop may take before the coordinator gives up on its threads: it then
releases its leases itself and exits. A Slurm job's ``scancel`` signals the Ray nodes at
the same moment as the coordinator, and every call into a Ray whose head is going down
waits about a minute, longer than Slurm waits before SIGKILL (``KillWait``, 30-60 s)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Backlog:
    """What is left of a job's work, and how much of it is done."""

    runs: tuple[db.RunRow, ...]
    """Runs not ended yet."""
    jobs: tuple[db.JobRow, ...]
    """Jobs not ended yet (only when the work is every queued run and job)."""
    evaluations: int
    """Evaluations recorded so far, by every run and job of the work."""
    progress: Mapping[int, db.JobProgress]
    """Each job's progress, by its id."""

    @property
    def empty(self) -> bool:
        return not self.runs and not self.jobs

    def held(self, now: datetime) -> list[str]:
        """Each unended run or job another coordinator holds a live lease on, as text."""
        return [
            f"{kind} {row.id} (held by {row.lease_owner} until {row.lease_expires_at:%H:%M:%S})"
            for kind, rows in (("run", self.runs), ("job", self.jobs))
            for row in rows
            if row.lease_expires_at is not None and row.lease_expires_at > now
        ]


def backlog(sessions: db.SessionFactory, study: int | None) -> Backlog:
    """The work left: a study's unended runs, or every unended run and job."""
    with sessions() as session:
        runs = db.list_runs(session, study_id=study)
        jobs = db.list_jobs(session) if study is None else []
        progress = db.job_progress(session, [j.id for j in jobs]) if jobs else {}
    return Backlog(
        runs=tuple(r for r in runs if r.status not in db.TERMINAL_RUN_STATUSES),
        jobs=tuple(j for j in jobs if j.status not in db.TERMINAL_RUN_STATUSES),
        evaluations=sum(r.evaluations for r in runs)
        + sum(p.evaluations for p in progress.values()),
        progress=progress,
    )


def joined_nodes(nodes: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each live node of ``ray.nodes()`` as ``address: N CPUs, physics F``."""
    described = []
    for node in nodes:
        if not node.get("Alive"):
            continue
        labels = node.get("Labels") or {}
        cpus = (node.get("Resources") or {}).get("CPU", 0)
        physics = labels.get(f"{LABEL_PREFIX}physics", "none (not a robofarm node)")
        where = node.get("NodeManagerAddress") or node.get("NodeID", "?")
        described.append(f"{where}: {cpus:g} CPUs, physics {physics}")
    return described


def _wait_for_nodes(
    ray_nodes: Callable[[], list[dict[str, Any]]],
    expected: int,
    timeout: float,
    log: Callable[[str], None],
) -> int:
    """Until ``expected`` nodes are alive or ``timeout`` passes; logs who joined."""
    deadline = time.monotonic() + timeout
    while True:
        alive = [n for n in ray_nodes() if n.get("Alive")]
        if len(alive) >= expected or time.monotonic() > deadline:
            break
        time.sleep(1.0)
    described = joined_nodes(alive)
    line = f"{len(alive)} of {expected} Ray nodes joined: " + "; ".join(described)
    if len(alive) < expected:
        line += (
            f" (after {timeout:g} s; a node that did not join says why above, e.g. other physics)"
        )
    log(line)
    return len(alive)


def drive_allocation(
    sessions: db.SessionFactory,
    *,
    study: int | None,
    ray_address: str,
    nodes: int,
    log: Callable[[str], None],
    progress: ShownProgress | None = None,
    concurrent_runs: int | None = None,
    lease_ttl: float = 60.0,
    poll_seconds: float = 5.0,
    join_timeout: float = 120.0,
    stop_grace: float = STOP_GRACE,
) -> int:
    """Drive the work on the allocation's cluster; the exit code the batch script reads:
    0 (``DONE``) when nothing is left, ``REQUEUE`` when a signal stopped it with work left
    after this job recorded an evaluation, 1 (``FAILED``) otherwise, said in a line."""
    start = backlog(sessions, study)
    if start.empty:
        log("nothing left to do: every run" + (" of the study" if study else "") + " has ended")
        return DONE
    watch = _StopWatch(sessions, study=study, start=start, log=log, grace=stop_grace)
    with stop_on_signals():
        try:
            watch.start()
            if not wait_for_port(ray_address, join_timeout):
                log(f"no Ray head answers at {ray_address} after {join_timeout:g} s")
                return FAILED
            farm = make_dispatcher(local=False, ray_address=ray_address)
            try:
                import ray

                _wait_for_nodes(ray.nodes, nodes, join_timeout, log)
                _drive(
                    sessions,
                    study=study,
                    farm=farm,
                    log=log,
                    progress=progress,
                    concurrent_runs=concurrent_runs,
                    lease_ttl=lease_ttl,
                    poll_seconds=poll_seconds,
                )
            finally:
                farm.close()
        except KeyboardInterrupt as stop:  # Stopped, or a signal before driving began
            watch.done.set()
            signal_name = stop.name if isinstance(stop, Stopped) else "a signal"
            return _stopped_code(sessions, study, start, f"stopped by {signal_name}", log)
        finally:
            watch.done.set()
    log(f"done: {backlog(sessions, study).evaluations - start.evaluations:,} evaluations this job")
    return DONE


def _drive(
    sessions: db.SessionFactory,
    *,
    study: int | None,
    farm: Any,
    log: Callable[[str], None],
    progress: ShownProgress | None,
    concurrent_runs: int | None,
    lease_ttl: float,
    poll_seconds: float,
) -> None:
    """``serve_runs`` until nothing is left; work held by another coordinator's live lease
    (a job before this one that was killed, not stopped) is waited for until it expires."""
    said: set[str] = set()
    while True:
        left = backlog(sessions, study)
        if left.empty:
            return
        serve_runs(
            sessions,
            local=False,
            ray_address=None,
            dispatcher=farm,
            poll_seconds=poll_seconds,
            once=True,
            lease_ttl=lease_ttl,
            log=log,
            concurrent_runs=concurrent_runs,
            progress=progress,
            run_ids=None if study is None else [r.id for r in left.runs],
        )
        after = backlog(sessions, study)
        if after.empty:
            return
        for held in after.held(datetime.now(UTC)):
            if held not in said:
                said.add(held)
                log(f"waiting for {held}")
        time.sleep(poll_seconds)


def _stopped_code(
    sessions: db.SessionFactory,
    study: int | None,
    start: Backlog,
    how: str,
    log: Callable[[str], None],
) -> int:
    """The exit code of a job that was stopped, and the line saying why it is."""
    end = backlog(sessions, study)
    if end.empty:
        log(f"{how} with nothing left to do")
        return DONE
    done = end.evaluations - start.evaluations
    if done <= 0:
        log(
            f"{how} before this job recorded an evaluation: not requeued (a time limit "
            "too short for the nodes to start?)"
        )
        return FAILED
    log(
        f"{how}: {done:,} evaluations recorded by this job, {len(end.runs)} runs and "
        f"{len(end.jobs)} jobs left, every lease released"
    )
    return REQUEUE


class _StopWatch(threading.Thread):
    """Ends the process ``grace`` seconds after a stop signal if driving has not ended by
    then: this process's leases are released directly, so the next job need not wait for
    them to expire, and the exit code is the one a clean stop would have given."""

    def __init__(
        self,
        sessions: db.SessionFactory,
        *,
        study: int | None,
        start: Backlog,
        log: Callable[[str], None],
        grace: float,
    ) -> None:
        super().__init__(name="stop-watch", daemon=True)
        self.done = threading.Event()
        self._sessions = sessions
        self._study = study
        self._start = start
        self._log = log
        self._grace = grace

    def run(self) -> None:
        while received() is None:
            if self.done.wait(0.2):
                return
        if self.done.wait(self._grace):
            return
        with self._sessions() as session:
            released = release_own_leases(session)
            session.commit()
        how = (
            f"stopped by {signal.Signals(received() or signal.SIGTERM).name}, the farm not "
            f"answering after {self._grace:g} s (its nodes going down too?); released "
            f"{', '.join(released) or 'no lease'} directly"
        )
        code = _stopped_code(self._sessions, self._study, self._start, how, self._log)
        sys.stderr.flush()
        os._exit(code)
