"""``robofarm posthoc`` and ``robofarm job``: the cost is told before anything is written
and a costly job needs --yes; bad flags are one line and exit 2; a job SIGKILLed mid-way
and resumed ends with the database of a job never interrupted."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from sqlalchemy import func, select

from robofarm import db
from robofarm.db.models import JobTask, Robot
from robofarm.experiments.posthoc import PosthocRequest, plan_posthoc
from tests.conftest import robofarm_command, run_cli
from tests.coordinator.job_helpers import dump_job, finished_run, sessions_at


def _jobs(sessions: db.SessionFactory) -> int:
    with sessions() as session:
        return len(db.list_jobs(session))


def test_cost_is_the_evaluations_at_the_runs_measured_rate(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    run_id = finished_run(sessions)
    with sessions() as session:
        plan = plan_posthoc(session, PosthocRequest(runs=(run_id,), samples=500))
        wall, evaluations = session.execute(
            select(func.sum(Robot.wall_seconds), func.sum(Robot.evaluations)).where(
                Robot.run_id == run_id
            )
        ).one()
    assert plan.evaluations == 4 * 500  # TINY's population of 4
    assert plan.seconds_per_evaluation == pytest.approx(wall / evaluations)
    assert plan.cpu_hours == pytest.approx(2000 * wall / evaluations / 3600)
    assert "2,000 evaluations under fast" in plan.cost_line()


def test_above_the_threshold_needs_yes_and_writes_nothing(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    run_id = str(finished_run(sessions))
    out = run_cli("posthoc", run_id, "--samples", "100000", "--queue-only", "--db", sqlite_url)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert "400,000 evaluations" in lines[0] and "CPU-hours" in lines[0]
    assert lines[-1].startswith("robofarm: error: --yes:") and len(lines) == 2
    assert _jobs(sessions) == 0
    out = run_cli(
        "posthoc", run_id, "--samples", "100000", "--queue-only", "--yes", "--db", sqlite_url
    )
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) == 1 and _jobs(sessions) == 1
    listed = run_cli("job", "list", "--db", sqlite_url)
    assert "0/4" in listed.stdout and "queued" in listed.stdout


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--generation", "first"], "--generation"),
        (["--samples", "0"], "--samples"),
        (["--generation", "9"], "generation: run 1 has no generation 9"),
        (["--study", "1"], "posthoc: give a RUN or --study S, one of them"),
    ],
)
def test_bad_flags_are_one_line_naming_them(sqlite_url: str, flags: list[str], named: str) -> None:
    finished_run(sessions_at(sqlite_url))
    out = run_cli("posthoc", "1", *flags, "--db", sqlite_url)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) <= 2 and named in out.stderr


def _done(url: str, job_id: int) -> int:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            query = select(func.count()).where(
                JobTask.job_id == job_id, JobTask.status != "pending"
            )
            return int(conn.execute(query).scalar_one())
    finally:
        engine.dispose()


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_same_database(database_url: str) -> None:
    sessions = sessions_at(database_url)
    run_id = str(finished_run(sessions))
    common = ["--samples", "4", "--seed", "9", "--local", "--json", "--db", database_url]
    made = run_cli("posthoc", run_id, "--queue-only", *common[:4], "--db", database_url)
    assert made.returncode == 0, made.stderr
    reference = int(made.stdout)
    assert run_cli("job", "resume", str(reference), *common[4:]).returncode == 0

    proc = subprocess.Popen(
        [*robofarm_command(), "posthoc", run_id, *common],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    job_id = reference + 1
    deadline = time.monotonic() + 120
    while _done(database_url, job_id) < 1 and proc.poll() is None:
        assert time.monotonic() < deadline, "no task finished"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _done(database_url, job_id) < 4, "the job ended before it was killed"
    with sessions() as session:
        job = db.get_job(session, job_id)
    assert job is not None and job.status == "running" and job.lease_owner is not None
    # Its 60-s lease is still live, but its holder is a dead process of this host.
    out = run_cli("job", "resume", str(job_id), *common[4:])
    assert out.returncode == 0, out.stderr
    assert "is gone: taking over" in out.stderr
    assert dump_job(sessions, job_id) == dump_job(sessions, reference)


def test_job_status_cancel_and_resume_of_an_ended_job(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    run_id = str(finished_run(sessions))
    made = run_cli("posthoc", run_id, "--samples", "2", "--queue-only", "--db", sqlite_url)
    assert made.returncode == 0, made.stderr
    job_id = made.stdout.strip()
    status = run_cli("job", "status", job_id, "--json", "--db", sqlite_url)
    assert status.returncode == 0, status.stderr
    shown = json.loads(status.stdout)
    assert (shown["status"], shown["tasks"], shown["max_evaluations"]) == ("queued", 4, 8)
    assert shown["mean_fitness_after"] is None
    cancelled = run_cli("job", "cancel", job_id, "--db", sqlite_url)
    assert cancelled.returncode == 0 and "cancelled" in cancelled.stdout
    again = run_cli("job", "resume", job_id, "--local", "--db", sqlite_url)
    assert again.returncode == 2
    assert again.stderr == f"robofarm: error: job {job_id}: is cancelled, nothing to resume\n"
    assert run_cli("job", "status", "99", "--db", sqlite_url).returncode == 2
