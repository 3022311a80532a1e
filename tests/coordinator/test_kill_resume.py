"""SIGKILL a real coordinator process at several points; the resumed run ends identical."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
from sqlalchemy import func, select

from robofarm import db
from robofarm.db.models import Robot
from tests.conftest import TINY, dump_run_at, robofarm_command, run_cli

SETS = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]


def _done(url: str, run_id: int) -> int:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            query = select(func.count()).where(Robot.run_id == run_id, Robot.status != "pending")
            return int(conn.execute(query).scalar_one())
    finally:
        engine.dispose()


def _create(url: str, seed: int) -> int:
    out = run_cli("run", "--queue-only", "--seed", str(seed), "--db", url, *SETS)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.strip())


@pytest.mark.slow
@pytest.mark.parametrize(
    "database", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def test_sigkill_at_several_points_then_resume(
    database: str, request: pytest.FixtureRequest
) -> None:
    url = request.getfixturevalue("sqlite_url" if database == "sqlite" else "postgres_url")
    reference = _create(url, seed=5)
    out = run_cli("resume", str(reference), "--local", "--json", "--db", url)
    assert out.returncode == 0, out.stderr

    run_id = _create(url, seed=5)
    for kill_at in (1, 5, 9):
        proc = subprocess.Popen(
            [
                *robofarm_command(),
                "resume",
                str(run_id),
                "--local",
                "--json",
                "--db",
                url,
                "--lease-ttl",
                "1",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 120
        while _done(url, run_id) < kill_at and proc.poll() is None:
            if time.monotonic() > deadline:
                proc.kill()
                pytest.fail(f"no progress to {kill_at} robots")
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        time.sleep(1.2)  # the dead coordinator's lease expires
    out = run_cli("resume", str(run_id), "--local", "--json", "--db", url, "--lease-ttl", "1")
    assert out.returncode == 0, out.stderr
    assert dump_run_at(url, run_id) == dump_run_at(url, reference)
