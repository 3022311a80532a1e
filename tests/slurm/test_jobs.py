"""``robofarm slurm`` against a real Slurm: a study longer than its jobs' time limit finishes
across requeues, a cancelled job loses nothing, a node of other physics is named and not
used, and no process of a job outlives it.

One host plays the cluster: two Ray nodes of one CPU each, as the two tasks of a job
(``--tasks-per-node 2``). Slurm checks its limits about every 30 s, so its signal comes up to
30 s from when it was asked for and a job may run up to 30 s past its limit; the timing
assertions allow that slack and no more.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.pool import NullPool

from tests.conftest import POSTGRES_ADMIN, dump_run_at, postgres_server_up, samples_per_robot
from tests.slurm.cluster import SlurmCluster

pytestmark = [pytest.mark.slurm, pytest.mark.postgres, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
OTHER_PYTHON = ROOT / ".cache" / "venv-mujoco-4.0.0" / "bin" / "python"
"""The lock with MuJoCo 4.0.0: other physics (tests/run makes it)."""

STUDY = """
name = "slurm"
seeds = [1, 2]

[base]
population_size = 8
offspring_size = 8
tournament_size = 2
generations = 60
physics = "fast"
duration = 3.0
learning_budget = 4

[factors]
survivor_selection = ["elitist", "generational"]
"""
"""Four runs of about 250 s of work on this machine's two CPUs: a job of the requeue test
does at most 85 s of it (its signal came 25 s late here), so the study takes three jobs or
more."""

TIME_LIMIT, WARNING = 90, 30
KILL_WAIT = 60
"""The longest KillWait (seconds from SIGTERM to SIGKILL) of a Slurm these tests expect."""
SLACK = 30
"""Slurm's resolution for signals and limits (its limits are checked about every 30 s)."""


def _robofarm(*args: str, cwd: Path, env: dict[str, str], timeout: float = 300) -> str:
    out = subprocess.run(
        [sys.executable, "-m", "robofarm", *args],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip()


def _new_database(name: str) -> str:
    admin = create_engine(POSTGRES_ADMIN, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as conn:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    admin.dispose()
    return POSTGRES_ADMIN.rsplit("/", 1)[0] + f"/{name}"


@pytest.fixture
def database() -> Iterator[str]:
    if not postgres_server_up():
        pytest.fail(f"PostgreSQL is not reachable at {POSTGRES_ADMIN}")
    name = f"robofarm_slurm_{os.getpid()}_{time.monotonic_ns() % 10**6}"
    yield _new_database(name)
    admin = create_engine(POSTGRES_ADMIN, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as conn:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


def _create_study(url: str, workdir: Path) -> tuple[int, list[int]]:
    design = workdir / "study.toml"
    design.write_text(STUDY)
    env = {**os.environ, "ROBOFARM_DATABASE_URL": url}
    study = int(_robofarm("study", "create", str(design), cwd=workdir, env=env))
    return study, _run_ids(url, study)


def _run_ids(url: str, study: int) -> list[int]:
    engine = create_engine(url, poolclass=NullPool)
    with engine.connect() as conn:
        rows = conn.execute(
            text("SELECT id FROM runs WHERE study_id = :s ORDER BY id"), {"s": study}
        )
        ids = [int(r[0]) for r in rows]
    engine.dispose()
    return ids


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """Every run of the study, driven uninterrupted by one coordinator on an embedded Ray."""
    workdir = tmp_path_factory.mktemp("reference")
    url = f"sqlite:///{workdir / 'reference.sqlite'}"
    study, runs = _create_study(url, workdir)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("RAY_", "SLURM_"))}
    _robofarm("study", "resume", str(study), "--db", url, cwd=workdir, env=env, timeout=900)
    return [dump_run_at(url, run) for run in runs]


def _submit(slurm: SlurmCluster, url: str, study: int, workdir: Path, *extra: str) -> str:
    argv = ["slurm", "--study", str(study), "--db", url, "--cpus-per-node", "2"]
    argv += ["--tasks-per-node", "2", "--submit", "--force", *extra]
    return _robofarm(*argv, cwd=workdir, env=slurm.env)


def _log(workdir: Path, study: int, job: str) -> str:
    return (workdir / f"robofarm-study-{study}-{job}.log").read_text(errors="replace")


def _times(log: str, pattern: str) -> list[datetime]:
    """When the batch script said each line matching ``pattern`` (its ``say`` stamps)."""
    stamp = r"robofarm slurm: (\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ) "
    return [
        datetime.strptime(m.group(1), "%Y-%m-%dT%H:%M:%SZ")
        for m in re.finditer(stamp + pattern, log)
    ]


def _processes_of(job: str) -> list[str]:
    """Every process still carrying the job's id in its environment (Slurm sets it in each
    of the job's processes, steps and Ray's children included)."""
    left = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if f"SLURM_JOB_ID={job}".encode() in environ:
            left.append(f"{entry.name}: {cmdline.decode(errors='replace')[:120]}")
    return left


def _assert_equal_to_reference(url: str, runs: list[int], reference: list[dict[str, Any]]) -> None:
    for run, expected in zip(runs, reference, strict=True):
        dump = dump_run_at(url, run)
        assert dump == expected, f"run {run} differs from the uninterrupted study's"
        charged = {r["robot_id"]: r["evaluations"] for r in dump["robots"]}
        assert samples_per_robot(url, run) == charged  # one result per robot, none twice


def test_a_study_longer_than_its_time_limit_finishes_across_requeues(
    slurm: SlurmCluster, database: str, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    study, runs = _create_study(database, tmp_path)
    job = _submit(slurm, database, study, tmp_path, "--time", "1:30", "--warning", str(WARNING))
    state, _ = slurm.wait_until_ended(job, timeout=1200)
    log = _log(tmp_path, study, job)
    assert state == "COMPLETED", log[-4000:]
    starts = _times(log, r"job \d+ \(restart (\d+)\)")
    warned = _times(log, "the time limit is near")
    assert len(starts) >= 3 and len(warned) == len(starts) - 1, log[-4000:]
    assert slurm.job_state(job)[1] == len(starts) - 1  # Slurm's own count of requeues
    for started, signalled in zip(starts, warned, strict=False):
        # The script's first line comes a second or two after the job starts.
        after = (signalled - started).total_seconds()
        assert TIME_LIMIT - WARNING - SLACK - 5 <= after <= TIME_LIMIT - WARNING + SLACK, log
    assert log.count("every lease released") == len(warned)
    assert "robofarm slurm-drive: done:" in log
    _assert_equal_to_reference(database, runs, reference)
    assert _processes_of(job) == []


def test_a_cancelled_job_loses_nothing_and_a_new_one_finishes_on_its_physics_only(
    slurm: SlurmCluster, database: str, reference: list[dict[str, Any]], tmp_path: Path
) -> None:
    if not OTHER_PYTHON.exists():
        pytest.fail(f"{OTHER_PYTHON}: missing; tests/run makes it")
    study, runs = _create_study(database, tmp_path)
    first = _submit(slurm, database, study, tmp_path, "--time", "10:00")
    total = sum(r["evaluations"] for dump in reference for r in dump["robots"])
    deadline = time.monotonic() + 600
    while _evaluations(database, study) < total // 2:  # mid-run, and half left to finish
        assert time.monotonic() < deadline, _log(tmp_path, study, first)[-3000:]
        time.sleep(1)
    slurm.run("scancel", first)
    state, took = slurm.wait_until_ended(first, timeout=180)
    log = _log(tmp_path, study, first)
    assert state == "CANCELLED", log[-3000:]
    assert took <= KILL_WAIT + SLACK  # stopped on SIGTERM, not left to SIGKILL's wait
    assert slurm.job_state(first)[1] == 0  # not requeued
    assert "every lease released" in log and "not requeued" in log, log[-3000:]
    assert total // 2 <= _evaluations(database, study) < total
    assert _leases(database, runs) == []
    for run in runs:  # what was recorded is whole: each robot's samples once
        dump = dump_run_at(database, run)
        done_robots = [r for r in dump["robots"] if r["status"] == "done"]
        assert samples_per_robot(database, run) == {
            r["robot_id"]: r["evaluations"] for r in done_robots
        }
    assert _processes_of(first) == []

    # A new submission, one of whose two nodes has other physics (its Python is the lock
    # with MuJoCo 4.0.0): that node is named in the log and does not join; the study
    # finishes on the other alone, equal to the uninterrupted study.
    wrapper = tmp_path / "python"
    wrapper.write_text(
        "#!/bin/bash\n"
        "# The workers' step runs other physics; the head, the coordinator and the rest this.\n"
        f'case " $* " in *" node worker "*) exec {OTHER_PYTHON} "$@" ;; esac\n'
        f'exec {sys.executable} "$@"\n'
    )
    wrapper.chmod(0o755)
    second = _submit(slurm, database, study, tmp_path, "--time", "10:00", "--python", str(wrapper))
    state, _ = slurm.wait_until_ended(second, timeout=900)
    log = _log(tmp_path, study, second)
    assert state == "COMPLETED", log[-4000:]
    refused = r"robofarm node: not joining: \S+ simulates physics [0-9a-f]{16} \(.*mujoco 4\.0\.0"
    assert re.search(refused, log), log[-4000:]
    assert "1 of 2 Ray nodes joined" in log, log[-4000:]
    _assert_equal_to_reference(database, runs, reference)
    assert _processes_of(second) == []


def _evaluations(url: str, study: int) -> int:
    engine = create_engine(url, poolclass=NullPool)
    with engine.connect() as conn:
        count = conn.execute(
            text("SELECT COALESCE(SUM(evaluations), 0) FROM runs WHERE study_id = :s"),
            {"s": study},
        ).scalar_one()
    engine.dispose()
    return int(count)


def _leases(url: str, runs: list[int]) -> list[tuple[int, str]]:
    """The leases still held on any of ``runs``: (run, owner)."""
    engine = create_engine(url, poolclass=NullPool)
    with engine.connect() as conn:
        rows = conn.execute(
            text(
                "SELECT id, lease_owner FROM runs WHERE lease_owner IS NOT NULL AND id = ANY(:ids)"
            ),
            {"ids": runs},
        ).all()
    engine.dispose()
    return [(int(r[0]), str(r[1])) for r in rows]


QUEUED_SETTINGS = {
    "population_size": 8,
    "offspring_size": 8,
    "tournament_size": 2,
    "generations": 8,
    "physics": "fast",
    "duration": 2.0,
    "learning_budget": 4,
}
"""Two runs of these, seeds 3 and 4: about half a minute of work on this machine."""


def _queue_runs(url: str, workdir: Path, env: dict[str, str]) -> list[int]:
    sets = [f"--set={key}={value}" for key, value in QUEUED_SETTINGS.items()]
    return [
        int(
            _robofarm(
                "run", "--queue-only", "--seed", seed, "--db", url, *sets, cwd=workdir, env=env
            )
        )
        for seed in ("3", "4")
    ]


def test_the_queued_work_runs_as_one_job(
    slurm: SlurmCluster, database: str, tmp_path: Path
) -> None:
    """``robofarm slurm --queued``: the job drives every queued run of the database to its
    end, and each equals the same run driven by one local coordinator."""
    here = {k: v for k, v in os.environ.items() if not k.startswith(("RAY_", "SLURM_"))}
    local = f"sqlite:///{tmp_path / 'reference.sqlite'}"
    expected_runs = _queue_runs(local, tmp_path, here)
    _robofarm(
        "coordinator", "--local", "--once", "--db", local, cwd=tmp_path, env=here, timeout=600
    )
    runs = _queue_runs(database, tmp_path, slurm.env)
    argv = ["slurm", "--queued", "--db", database, "--cpus-per-node", "2"]
    argv += ["--tasks-per-node", "2", "--submit", "--force", "--time", "10:00"]
    job = _robofarm(*argv, cwd=tmp_path, env=slurm.env)
    state, _ = slurm.wait_until_ended(job, timeout=900)
    log = (tmp_path / f"robofarm-queued-{job}.log").read_text(errors="replace")
    assert state == "COMPLETED", log[-4000:]
    assert "robofarm slurm-drive: done:" in log, log[-4000:]
    for run, expected in zip(runs, expected_runs, strict=True):
        dump = dump_run_at(database, run)
        assert dump["run"]["status"] == "finished", log[-4000:]
        assert dump == dump_run_at(local, expected), f"run {run} differs from the local run"
    assert _leases(database, runs) == []
    assert _processes_of(job) == []
