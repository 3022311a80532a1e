"""``robofarm study``: create from a TOML file or the paper's preset (rows only: neither
Ray nor MuJoCo is imported), status, cancel, resume, and the runs table's columns."""

from __future__ import annotations

from pathlib import Path

from robofarm import db
from tests.cli.test_cli_database import probe, workdir
from tests.conftest import TINY

__all__ = ["workdir"]  # the fixture, used by name

_BASE = "\n".join(
    f"{key} = {'false' if value is None else value!r}".replace("'", '"')
    for key, value in TINY.items()
    if key not in ("learning_budget", "max_evaluations")
)
TOML = f"""
name = "tiny"
preset = "quick"
seeds = [1, 2]

[base]
{_BASE}

[factors]
survivor_selection = ["elitist", "generational"]
learning_budget = [2, 1]
"""


def _runs(url: str) -> list[db.RunRow]:
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            return db.list_runs(session)
    finally:
        engine.dispose()


def test_paper_study_costs_35000_cpu_hours_and_needs_yes(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 's.sqlite'}"
    out = probe(workdir, "study", "create", "--preset", "paper-study", "--db", url)
    assert out.returncode == 2
    cost, refusal = out.stderr.splitlines()
    assert cost.startswith("robofarm study create: 48 runs, 48,052,800 evaluations: about ")
    hours = float(cost.split("about ")[1].split(" CPU-hours")[0].replace(",", ""))
    assert 34_000 < hours < 36_000  # the paper's study under its own physics
    assert refusal.startswith("robofarm: error: --yes: this study costs 35,")
    assert "add --yes" in refusal
    assert out.heavy == [] and not (workdir / "s.sqlite").exists()  # nothing written


def test_a_small_study_is_made_without_yes_its_cost_printed(workdir: Path) -> None:
    path = workdir / "tiny.toml"
    path.write_text(TOML)
    url = f"sqlite:///{workdir / 's.sqlite'}"
    out = probe(workdir, "study", "create", str(path), "--db", url)
    assert out.returncode == 0, out.stderr
    assert out.stderr.startswith("robofarm study create: 8 runs, ")
    assert "CPU-hours at an estimated" in out.stderr.splitlines()[0]


def test_paper_study_preset_queues_48_runs_without_ray_or_mujoco(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 's.sqlite'}"
    out = probe(workdir, "study", "create", "--preset", "paper-study", "--yes", "--db", url)
    assert out.returncode == 0, out.stderr
    assert out.heavy == []  # no farm, no simulator: queueing is writing rows
    assert out.stdout.strip() == "1"
    assert "48 runs queued, 4 conditions x 12 seeds" in out.stderr
    runs = _runs(url)
    assert len(runs) == 48
    assert {run.condition for run in runs} == {
        "survivor_selection=elitist, learning_budget=30",
        "survivor_selection=elitist, learning_budget=1",
        "survivor_selection=generational, learning_budget=30",
        "survivor_selection=generational, learning_budget=1",
    }
    table = probe(workdir, "runs", "--db", url)
    header, first = table.stdout.splitlines()[:2]
    assert "seed" in header and "study" in header and "condition" in header
    assert "survivor_selection=elitist, learning_budget=30" in first


def test_a_bad_file_is_exit_2_naming_the_field_and_writes_nothing(workdir: Path) -> None:
    path = workdir / "bad.toml"
    path.write_text(TOML.replace("[2, 1]", "[2, 0]"))
    url = f"sqlite:///{workdir / 's.sqlite'}"
    out = probe(workdir, "study", "create", str(path), "--db", url)
    assert out.returncode == 2
    assert f"{path}: factors.learning_budget: level 0" in out.stderr
    assert out.heavy == []
    assert not (workdir / "s.sqlite").exists()  # refused before any database is touched
    both = probe(workdir, "study", "create", str(path), "--preset", "paper-study", "--db", url)
    assert both.returncode == 2 and "one of them" in both.stderr


def test_status_cancel_and_resume(workdir: Path) -> None:
    path = workdir / "tiny.toml"
    path.write_text(TOML.replace("seeds = [1, 2]", "seeds = [1]"))
    url = f"sqlite:///{workdir / 's.sqlite'}"
    assert probe(workdir, "study", "create", str(path), "--db", url).returncode == 0
    listing = probe(workdir, "study", "status", "--db", url)
    assert listing.stdout.splitlines()[1].split()[:3] == ["1", "queued", "4"]
    one = probe(workdir, "study", "status", "1", "--db", url)
    assert "survivor_selection=generational, learning_budget=1" in one.stdout
    missing = probe(workdir, "study", "status", "7", "--db", url)
    assert missing.returncode == 2 and "study 7: no such study" in missing.stderr

    # cancel one run by hand; resume drives the other three to their end
    assert probe(workdir, "cancel", "4", "--db", url).returncode == 0
    resumed = probe(workdir, "study", "resume", "1", "--local", "--json", "--db", url)
    assert resumed.returncode == 0, resumed.stderr
    assert "drove 3 runs" in resumed.stdout
    assert [run.status for run in _runs(url)] == ["finished"] * 3 + ["cancelled"]
    again = probe(workdir, "study", "resume", "1", "--db", url)
    assert "nothing to resume" in again.stdout and again.heavy == []
    cancel = probe(workdir, "study", "cancel", "1", "--db", url)
    assert "nothing to cancel" in cancel.stdout


def test_report_names_a_missing_study_and_a_bad_by(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 's.sqlite'}"
    path = workdir / "tiny.toml"
    path.write_text(TOML)
    assert probe(workdir, "study", "create", str(path), "--db", url).returncode == 0
    missing = probe(workdir, "report", "--study", "7", "--db", url, "--out", str(workdir / "r"))
    assert missing.returncode == 2 and "--study: no study 7" in missing.stderr
    assert missing.heavy == []
    assert not (workdir / "r").exists()
