"""``robofarm slurm``: what it refuses (exit 2, one line naming the option, nothing written),
what it prints before writing or submitting, and that it never overwrites a script unasked.
tests/slurm submits its scripts to a real Slurm."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from tests.conftest import run_cli

pytestmark = pytest.mark.postgres


def _study(url: str, *preset: str) -> str:
    out = run_cli("study", "create", "--preset", *preset, "--db", url)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def _slurm(*args: str, cwd: Path, env: dict[str, str] | None = None) -> tuple[int, str, str]:
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "robofarm", "slurm", *args],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=120,
    )  # fmt: skip
    return done.returncode, done.stdout, done.stderr


def test_a_sqlite_database_is_refused_saying_why(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    code, _, err = _slurm("--study", "1", "--cpus-per-node", "4", "--time", "60", "--db", url,
                          cwd=tmp_path)  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert "--db" in err and "shared file system" in err and "PostgreSQL" in err
    assert list(tmp_path.iterdir()) == []  # not even the database file


def test_the_work_is_named_and_must_exist(tmp_path: Path, postgres_url: str) -> None:
    _study(postgres_url, "paper-reduced")
    code, _, err = _slurm("--cpus-per-node", "4", "--time", "60", "--db", postgres_url,
                          cwd=tmp_path)  # fmt: skip
    assert code == 2 and "--study N or --queued" in err
    code, _, err = _slurm("--study", "9", "--cpus-per-node", "4", "--time", "60",
                          "--db", postgres_url, cwd=tmp_path)  # fmt: skip
    assert code == 2 and "--study 9: no such study" in err
    assert list(tmp_path.iterdir()) == []


def test_it_prints_what_is_left_writes_the_script_and_never_overwrites_it(
    tmp_path: Path, postgres_url: str
) -> None:
    study = _study(postgres_url, "paper-reduced")
    args = ["--study", study, "--cpus-per-node", "8", "--nodes", "2", "--time", "1:00:00"]
    code, out, err = _slurm(*args, "--db", postgres_url, cwd=tmp_path)
    assert code == 0, err
    script = tmp_path / f"robofarm-study-{study}.sbatch"
    assert out.strip() == str(script)
    cost = err.splitlines()[0]
    assert cost.startswith(f"robofarm slurm: study {study}: ")
    assert " runs left, " in cost and "CPU-hours" in cost
    assert "on 2 nodes x 8 CPUs for 0-01:00:00 a job: at least 1 job" in cost
    assert stat.S_IMODE(script.stat().st_mode) == 0o700  # it holds the database URL
    text = script.read_text()
    assert f"#SBATCH --job-name=robofarm-study-{study}" in text
    script.write_text("# the user's own edits\n")
    code, _, err = _slurm(*args, "--db", postgres_url, cwd=tmp_path)
    assert code == 2 and "exists" in err and "--force" in err
    assert script.read_text() == "# the user's own edits\n"
    code, _, err = _slurm(*args, "--force", "--db", postgres_url, cwd=tmp_path)
    assert code == 0
    again = script.read_text()
    assert again.replace(" --force", "", 1) == text  # the same script, its comment apart


def test_submitting_work_above_the_threshold_needs_yes(tmp_path: Path, postgres_url: str) -> None:
    created = run_cli("study", "create", "--preset", "paper-study", "--yes", "--db", postgres_url)
    assert created.returncode == 0, created.stderr
    study = created.stdout.strip()
    args = ["--study", study, "--cpus-per-node", "64", "--nodes", "4", "--time", "2-00"]
    code, _, err = _slurm(*args, "--submit", "--db", postgres_url, cwd=tmp_path)
    cost, refusal = err.splitlines()
    assert code == 2
    assert "48 runs left, 48,052,800 evaluations, about 35," in cost
    assert "at least 3 jobs" in cost  # 35,371 CPU-hours: 138 h on 256 CPUs, 2 days a job
    assert refusal.startswith("robofarm: error: --yes: ") and "add --yes" in refusal
    assert list(tmp_path.iterdir()) == []


def test_submitting_where_there_is_no_sbatch_says_where_to_run_it(
    tmp_path: Path, postgres_url: str
) -> None:
    study = _study(postgres_url, "paper-reduced")
    empty = tmp_path / "bin"
    empty.mkdir()
    code, _, err = _slurm("--study", study, "--cpus-per-node", "4", "--time", "60", "--submit",
                          "--db", postgres_url, cwd=tmp_path, env={"PATH": str(empty)})  # fmt: skip
    assert code == 2 and "no sbatch here" in err and "login node" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin"]  # no script written


def test_an_ended_study_has_nothing_to_submit(tmp_path: Path, postgres_url: str) -> None:
    study = _study(postgres_url, "paper-reduced")
    assert run_cli("study", "cancel", study, "--db", postgres_url).returncode == 0
    code, out, _ = _slurm("--study", study, "--cpus-per-node", "4", "--time", "60",
                          "--db", postgres_url, cwd=tmp_path)  # fmt: skip
    assert code == 0 and "nothing to submit" in out
    assert list(tmp_path.iterdir()) == []


def test_a_limit_too_short_for_its_warning_is_refused(tmp_path: Path, postgres_url: str) -> None:
    study = _study(postgres_url, "paper-reduced")
    code, _, err = _slurm("--study", study, "--cpus-per-node", "4", "--time", "5",
                          "--warning", "180", "--db", postgres_url, cwd=tmp_path)  # fmt: skip
    assert code == 2 and "--time 0-00:05:00: shorter than twice --warning" in err
