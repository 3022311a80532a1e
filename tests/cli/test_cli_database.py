"""The CLI's dealings with its database as users meet them: hints that open the same
database, errors that name it, reads that never create one, and answers the database
alone can give (a rejected config, a finished run) given without loading Ray or MuJoCo.

Commands run in a subprocess through a probe that also reports which heavy modules got
imported: asserting what was never imported is what makes "fast" testable without timing.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from robofarm import db
from tests.conftest import TINY, robofarm_command

HEAVY = ("ray", "mujoco", "skopt", "sklearn")
"""What a command answering from its arguments or the database alone must not import."""

_PROBE = f"""
import json, sys
from robofarm.cli import main
try:
    code = main(sys.argv[2:])
except SystemExit as stop:
    code = stop.code
with open(sys.argv[1], "w") as out:
    json.dump(sorted(m for m in {HEAVY!r} if m in sys.modules), out)
sys.exit(code)
"""

_TINY_SETS = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]


@dataclass(frozen=True)
class Probed:
    returncode: int
    stdout: str
    stderr: str
    heavy: list[str]
    """The modules of ``HEAVY`` the command imported."""


def _env() -> dict[str, str]:
    """This environment without a database URL, so that the default is the default."""
    return {k: v for k, v in os.environ.items() if k != db.ENV_DATABASE_URL}


def probe(cwd: Path, *args: str) -> Probed:
    """``robofarm ARGS`` run in ``cwd`` (in a fresh interpreter), and what it imported."""
    report = cwd.parent / f"{cwd.name}.imports.json"
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(report), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
    )
    heavy: list[str] = json.loads(report.read_text())
    report.unlink()
    return Probed(out.returncode, out.stdout, out.stderr, heavy)


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """An empty directory to run commands in (the probe's report goes beside it)."""
    path = tmp_path / "work"
    path.mkdir()
    return path


def test_help_and_bad_flags_load_neither_ray_nor_the_simulator(workdir: Path) -> None:
    helped = probe(workdir, "--help")
    assert helped.returncode == 0 and "resume" in helped.stdout
    assert helped.heavy == []
    for args in (("run", "--bogus"), ("resume",), ("evaluate", "-", "--preset", "turbo")):
        bad = probe(workdir, *args)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert bad.heavy == [], args


def test_a_rejected_config_loads_nothing_heavy_and_touches_no_database(workdir: Path) -> None:
    out = probe(workdir, "run", "--set", "population_size=1")
    assert out.returncode == 2
    assert out.stderr == (
        "robofarm: error: population_size: Input should be greater than or equal to 2\n"
    )
    assert out.heavy == []
    assert list(workdir.iterdir()) == []


@pytest.mark.parametrize(
    "command",
    [
        ("runs",),
        ("resume", "1"),
        ("cancel", "1"),
        ("recheck", "1"),
        ("report", "--out", "r"),
        ("render", "--run", "1", "--robot", "0"),
        ("posthoc", "1"),
        ("job", "list"),
        ("job", "resume", "1"),
    ],
    ids=lambda command: "-".join(command[:2]) if command[0] == "job" else command[0],
)
def test_a_read_command_never_creates_a_database(workdir: Path, command: tuple[str, ...]) -> None:
    given = probe(workdir, *command, "--db", "sqlite:///tut.sqlite")
    assert given.returncode == 2
    assert given.stderr == (
        "robofarm: error: --db: tut.sqlite: no such file "
        "(`robofarm run --db sqlite:///tut.sqlite` creates a database)\n"
    )
    default = probe(workdir, *command)
    assert default.returncode == 2
    assert default.stderr == (
        "robofarm: error: --db: robofarm.sqlite: no such file (`robofarm run` creates a database)\n"
    )
    drawn = ["mujoco"] if command[0] == "render" else []  # render draws with MuJoCo
    assert given.heavy == default.heavy == drawn
    assert list(workdir.iterdir()) == []  # no database, no -wal, no -shm, no report


def test_commands_that_make_runs_create_the_database(workdir: Path) -> None:
    made = probe(workdir, "run", "--queue-only", "--db", "sqlite:///tut.sqlite")
    assert made.returncode == 0 and made.stdout == "1\n", made.stderr
    assert (workdir / "tut.sqlite").is_file()
    listed = probe(workdir, "runs", "--db", "sqlite:///tut.sqlite")
    assert listed.returncode == 0 and "queued" in listed.stdout


def test_hints_carry_the_db_they_were_given(workdir: Path) -> None:
    queued = probe(workdir, "run", "--queue-only", "--db", "sqlite:///q.sqlite")
    assert queued.stderr == (
        "run 1 queued; a coordinator drives it: `robofarm coordinator --db sqlite:///q.sqlite` "
        "(or `robofarm serve --db sqlite:///q.sqlite`)\n"
    )
    by_default = probe(workdir, "run", "--queue-only")
    assert by_default.stderr == (
        "run 1 queued; a coordinator drives it: `robofarm coordinator` (or `robofarm serve`)\n"
    )
    assert (workdir / "robofarm.sqlite").is_file()
    empty = workdir / "empty.sqlite"
    engine = db.make_engine(f"sqlite:///{empty}")
    db.migrate(engine)
    engine.dispose()
    listing = probe(workdir, "runs", "--db", "sqlite:///empty.sqlite")
    assert listing.stdout == (
        "no runs yet: start one with `robofarm run --preset quick --db sqlite:///empty.sqlite`\n"
    )
    report = probe(workdir, "report", "--db", "sqlite:///empty.sqlite")
    assert report.returncode == 2
    assert report.stderr == (
        "robofarm: error: --db: sqlite:///empty.sqlite: no runs "
        "(start one with `robofarm run --db sqlite:///empty.sqlite`)\n"
    )


def test_hints_and_errors_hide_the_password() -> None:
    from robofarm.db.naming import db_option, shown

    url = "postgresql://farmer:s3cret@db.example/robofarm"
    assert db_option(url) == " --db 'postgresql://farmer:***@db.example/robofarm'"
    assert shown(url) == "postgresql+psycopg://farmer:***@db.example/robofarm"
    assert db_option(None) == ""
    assert db_option("sqlite:///a b.sqlite") == " --db 'sqlite:///a b.sqlite'"


def test_resume_answers_from_the_database_before_starting_ray(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 'r.sqlite'}"
    driven = probe(workdir, "run", "--local", "--json", "--seed", "3", *_TINY_SETS, "--db", url)
    assert driven.returncode == 0, driven.stderr
    assert driven.stderr.splitlines()[0] == (
        f"run 1 created; resume it with `robofarm resume 1 --db {url} --local`"
    )
    summary = json.loads(driven.stdout)

    # Without --local: driving would start Ray, and there is nothing to drive.
    finished = probe(workdir, "resume", "1", "--json", "--db", url)
    assert finished.returncode == 0, finished.stderr
    assert json.loads(finished.stdout) == summary
    assert finished.stderr == "run 1: already finished, nothing to resume\n"
    as_text = probe(workdir, "resume", "1", "--db", url)
    assert as_text.stdout == (
        f"run 1 finished: generation 2, {summary['evaluations']} evaluations, "
        f"best so far {summary['best_so_far']:.4f} m\n"
    )

    assert probe(workdir, "run", "--queue-only", "--db", url).returncode == 0  # run 2
    assert probe(workdir, "cancel", "2", "--db", url).returncode == 0
    cancelled = probe(workdir, "resume", "2", "--db", url)
    assert cancelled.returncode == 2
    assert cancelled.stderr == "robofarm: error: run 2: is cancelled, nothing to resume\n"

    assert probe(workdir, "run", "--queue-only", "--db", url).returncode == 0  # run 3
    engine = db.make_engine(url)
    with db.session_factory(engine)() as session:
        assert db.claim_run(session, 3, "elsewhere", 600.0)
        session.commit()
    engine.dispose()
    leased = probe(workdir, "resume", "3", "--db", url)
    assert leased.returncode == 1
    assert leased.stderr.startswith("robofarm: error: run 3: driven by elsewhere (lease until ")

    missing = probe(workdir, "resume", "9", "--db", url)
    assert missing.returncode == 2
    assert missing.stderr == f"robofarm: error: run 9: no such run in {url}\n"
    for probed in (finished, as_text, cancelled, leased, missing):
        assert probed.heavy == []


def test_every_command_that_misses_a_run_names_the_database(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 'm.sqlite'}"
    assert probe(workdir, "run", "--queue-only", "--db", url).returncode == 0
    expected = f"robofarm: error: run 9: no such run in {url}\n"
    for command in ("resume", "cancel", "recheck"):
        out = probe(workdir, command, "9", "--db", url)
        assert (out.returncode, out.stderr) == (2, expected), command
        assert out.heavy == [], command
    report = probe(workdir, "report", "--runs", "9", "--db", url)
    assert report.returncode == 2
    assert report.stderr == f"robofarm: error: --runs: no run 9 in {url}\n"
    render = probe(workdir, "render", "--run", "9", "--robot", "0", "--db", url)
    assert render.returncode == 2
    assert render.stderr == f"robofarm: error: --run: run 9: no such run in {url}\n"


def test_serve_without_a_coordinator_names_the_one_to_start(tmp_path: Path) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    url = f"sqlite:///{tmp_path / 'api.sqlite'}"
    process = subprocess.Popen(
        [*robofarm_command(), "serve", "--no-coordinator", "--port", str(port), "--db", url],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        env={**_env(), "PYTHONUNBUFFERED": "1"},
    )
    assert process.stderr is not None
    lines: list[str] = []
    try:
        for line in process.stderr:
            lines.append(line)
            if "API on" in line:
                break
        process.send_signal(signal.SIGTERM)
        process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert (
        f"robofarm serve: no coordinator here: runs stay queued for a "
        f"`robofarm coordinator --db {url}`\n"
    ) in lines, lines
    assert (tmp_path / "api.sqlite").is_file()  # serve makes runs: it creates its database
