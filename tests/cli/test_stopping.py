"""SIGTERM and SIGINT stop ``robofarm run``, ``resume`` and ``coordinator`` cleanly: one
line, exit 128 + the signal, the lease released, and the resumed run as if never stopped."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from robofarm import db
from robofarm.db.models import Robot, Run
from tests.conftest import TINY, dump_run_at, robofarm_command, run_cli

# Long enough (7 generations of 4 robots) that a signal lands mid-run.
SETTINGS = {**TINY, "generations": 6}
SETS = [f"--set={k}={'null' if v is None else v}" for k, v in SETTINGS.items()]
NOISE = ("Traceback", "SIGTERM received", "[C++]", "core_worker", "logging.cc", "Error")


def _finished_robots(url: str) -> int:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            query = select(func.count()).where(Robot.status != "pending")
            return int(conn.execute(query).scalar_one())
    finally:
        engine.dispose()


def _lease(url: str, run_id: int) -> tuple[str, str | None]:
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            row = conn.execute(select(Run.status, Run.lease_owner).where(Run.id == run_id)).one()
            return str(row.status), row.lease_owner
    finally:
        engine.dispose()


def _signal_after_a_robot(
    url: str, args: list[str], signum: int, *, home: Path | None = None
) -> tuple[int, str]:
    """Start ``robofarm *args`` (with ``home`` as HOME if given), send ``signum`` once a
    robot of its run has a result; its exit code and standard error."""
    engine = db.make_engine(url)
    db.migrate(engine)  # as the command does: the test may look before it has
    engine.dispose()
    before = _finished_robots(url)
    proc = subprocess.Popen(
        [*robofarm_command(), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=None if home is None else {**os.environ, "HOME": str(home)},
    )
    deadline = time.monotonic() + 180
    while _finished_robots(url) <= before:
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no robot finished; stderr: {proc.communicate()[1]}")
        time.sleep(0.05)
    os.kill(proc.pid, signum)
    _, stderr = proc.communicate(timeout=120)
    return proc.returncode, stderr


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The dump of a run of seed 5 driven to its end without a stop (in this process:
    the command line's run of the same config and seed gives the same database)."""
    from robofarm.coordinator.config import build_config
    from robofarm.coordinator.dispatch import LocalDispatcher
    from robofarm.coordinator.runner import Coordinator

    engine = db.make_engine(f"sqlite:///{tmp_path_factory.mktemp('reference') / 'r.sqlite'}")
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(preset="quick", overrides={**SETTINGS, "seed": 5})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=5)
        session.commit()
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    with sessions() as session:
        dump = db.dump_run(session, run_id)
    engine.dispose()
    return dump


def _check_stopped(
    url: str, run_id: int, signum: int, code: int, stderr: str, *, flags: str
) -> None:
    name = signal.Signals(signum).name
    assert code == 128 + signum, stderr
    lines = stderr.splitlines()
    assert not any(noise in stderr for noise in NOISE), stderr
    assert lines[-1] == (
        f"robofarm: stopped by {name}; run {run_id} is resumable: "
        f"`robofarm resume {run_id} --db {url}{flags}`"
    )
    # The lease is released: the run is resumable now, not once the lease expires.
    assert _lease(url, run_id) == ("running", None)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_local_run_with_one_line_and_resume_finishes_it(
    tmp_path: Path, signum: int, reference: dict[str, Any]
) -> None:
    url = f"sqlite:///{tmp_path / 'a.sqlite'}"
    args = ["run", "--local", "--json", "--seed", "5", "--db", url, *SETS]
    code, stderr = _signal_after_a_robot(url, args, signum)
    _check_stopped(url, 1, signum, code, stderr, flags=" --local")
    assert len(stderr.splitlines()) == 2 and stderr.startswith("run 1 created;")
    out = run_cli("resume", "1", "--local", "--json", "--db", url)
    assert out.returncode == 0, out.stderr
    assert dump_run_at(url, 1) == reference


def test_sigterm_stops_a_coordinator_naming_the_run_it_drove(
    tmp_path: Path, reference: dict[str, Any]
) -> None:
    url = f"sqlite:///{tmp_path / 'a.sqlite'}"
    queued = run_cli("run", "--queue-only", "--seed", "5", "--db", url, *SETS)
    assert queued.returncode == 0 and queued.stdout.strip() == "1", queued.stderr
    args = ["coordinator", "--local", "--poll", "0.2", "--db", url]
    code, stderr = _signal_after_a_robot(url, args, signal.SIGTERM)
    _check_stopped(url, 1, signal.SIGTERM, code, stderr, flags=" --local")
    # Before the stop line only the coordinator's own log lines.
    assert all(line.startswith("robofarm coordinator: ") for line in stderr.splitlines()[:-1])
    out = run_cli("coordinator", "--local", "--once", "--db", url)
    assert out.returncode == 0, out.stderr
    assert dump_run_at(url, 1) == reference


@pytest.mark.ray
@pytest.mark.slow
def test_sigterm_stops_a_run_on_ray_without_ray_s_crash_report(
    tmp_path: Path, reference: dict[str, Any]
) -> None:
    """Under Ray, SIGTERM ran ray.init's handler (sys.exit) after Ray's C++ failure handler
    printed ``*** SIGTERM received`` and a stack; now it is one line, and Ray is shut down.

    In a new HOME, as on a machine's first run: Ray's own making of ``~/.ray/auth_token``
    logged a line of its own there, so the output was not the two lines of every later run.
    """
    url = f"sqlite:///{tmp_path / 'a.sqlite'}"
    args = ["run", "--json", "--seed", "5", "--db", url, *SETS]
    home = tmp_path / "home"
    home.mkdir()
    code, stderr = _signal_after_a_robot(url, args, signal.SIGTERM, home=home)
    _check_stopped(url, 1, signal.SIGTERM, code, stderr, flags="")
    assert len(stderr.splitlines()) == 2 and stderr.startswith("run 1 created;"), stderr
    assert len((home / ".ray" / "auth_token").read_text().strip()) == 64
    out = run_cli("resume", "1", "--local", "--json", "--db", url)
    assert out.returncode == 0, out.stderr
    assert dump_run_at(url, 1) == reference
