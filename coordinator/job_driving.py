"""Driving a job in this process (``robofarm posthoc``, ``robofarm job resume``) and
listing jobs: the command line's side of ``coordinator.jobs``, as ``robofarm.coordinator.driving``
is
for runs. SIGINT and SIGTERM stop a job cleanly: its lease is released, so it can be
resumed at once, and ``Stopped`` says so."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from robofarm import db

if TYPE_CHECKING:
    from robofarm.coordinator.jobs import JobStatus

__all__ = ["drive_job", "job_summary", "jobs_table"]


class _Bar:
    """A tqdm bar of the job's tasks on a terminal; elsewhere (a log, CI) a line at each
    tenth of them, as a coordinator logs a job, for a bar off a terminal is one long line
    of carriage returns."""

    def __init__(self, enabled: bool) -> None:
        from robofarm.coordinator.work import JobLog

        self._enabled = enabled and sys.stderr.isatty()
        self._lines = JobLog(_to_stderr) if enabled and not self._enabled else None
        self._bar: object | None = None

    def __call__(self, status: JobStatus) -> None:
        if self._lines is not None:
            self._lines(status)
        if not self._enabled:
            return
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(
                total=status.tasks_total,
                initial=status.tasks_done,
                desc=f"job {status.job_id}",
                unit="robot",
                file=sys.stderr,
            )
        bar = self._bar
        assert isinstance(bar, tqdm)
        bar.update(status.tasks_done - bar.n)

    def close(self) -> None:
        if self._bar is not None:
            from tqdm import tqdm

            assert isinstance(self._bar, tqdm)
            self._bar.close()


def _to_stderr(message: str) -> None:
    sys.stderr.write(f"robofarm: {message}\n")
    sys.stderr.flush()


def job_summary(sessions: db.SessionFactory, job_id: int) -> dict[str, object]:
    """The job's status and progress, and its tasks' mean fitness before and after."""
    with sessions() as session:
        job = db.get_job(session, job_id)
        if job is None:
            raise db.NotFoundError(f"job: no job {job_id}")
        progress = db.job_progress(session, [job_id]).get(job_id)
        tasks = db.job_tasks(session, job_id)
    before = [t.fitness_before for t in tasks if t.fitness_before is not None]
    after = [t.fitness for t in tasks if t.fitness is not None and t.status == "done"]
    return {
        "job": job_id,
        "kind": job.kind,
        "status": job.status,
        "tasks": len(tasks),
        "tasks_done": 0 if progress is None else progress.done,
        "tasks_failed": 0 if progress is None else progress.failed,
        "evaluations": 0 if progress is None else progress.evaluations,
        "max_evaluations": 0 if progress is None else progress.max_evaluations,
        "mean_fitness_before": sum(before) / len(before) if before else None,
        "mean_fitness_after": sum(after) / len(after) if after else None,
    }


def drive_job(
    sessions: db.SessionFactory,
    job_id: int,
    *,
    local: bool,
    ray_address: str | None,
    progress: bool,
    lease_ttl: float = 60.0,
) -> dict[str, object]:
    """Drive ``job_id`` to its end here; its summary. The farm and the learner are
    imported only now: listing or showing jobs loads neither."""
    from robofarm.coordinator.driving import make_dispatcher
    from robofarm.coordinator.jobs import JobCoordinator
    from robofarm.coordinator.stopping import stop_on_signals, stopped

    with stop_on_signals():
        bar = _Bar(progress)
        try:
            dispatcher = make_dispatcher(local=local, ray_address=ray_address)
            try:
                JobCoordinator(
                    sessions=sessions, dispatcher=dispatcher, progress=bar, lease_ttl=lease_ttl
                ).run(job_id)
            finally:
                bar.close()
                dispatcher.close()
        except KeyboardInterrupt as interrupt:
            raise stopped((), interrupt) from None
    return job_summary(sessions, job_id)


def jobs_table(sessions: db.SessionFactory) -> str:
    with sessions() as session:
        jobs = db.list_jobs(session)
        progress = db.job_progress(session, [job.id for job in jobs])
    if not jobs:
        return "no jobs yet: make one with `robofarm posthoc RUN`"
    lines = [f"{'id':>4}  {'kind':<8}  {'status':<9}  {'tasks':>11}  {'evaluations':>21}  source"]
    for job in jobs:
        p = progress.get(job.id)
        tasks = "-" if p is None else f"{p.done + p.failed}/{p.tasks}"
        evaluations = "-" if p is None else f"{p.evaluations:,}/{p.max_evaluations:,}"
        runs = job.config.get("runs", [])
        source = (
            f"study {job.source_study_id}"
            if job.source_study_id is not None
            else "runs " + ",".join(str(r) for r in runs)
            if runs
            else "random robots"
        )
        lines.append(
            f"{job.id:>4}  {job.kind:<8}  {job.status:<9}  {tasks:>11}  {evaluations:>21}  {source}"
        )
    return "\n".join(lines)
