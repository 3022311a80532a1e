"""``robofarm runs``: the table and ``--json`` show each run's state as it is (running only
under a live lease, stopped when nothing drives it), its best fitness, its physics, its
stack's fingerprint (``unknown`` for a run recorded without one), its times, and why a run
is waiting; ``--status`` picks one state."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest

from robofarm import db
from robofarm.cli import main
from robofarm.coordinator.config import build_config
from robofarm.worker import stack
from tests.conftest import TINY

WAITING = (
    "no node of the farm has physics 0123456789abcdef (mujoco 4.0.1); nodes have: mujoco 4.2.0"
)


def _database(tmp_path: Path) -> tuple[str, dict[str, Any]]:
    """Run 1 with this process's stack, waiting, and a completed generation; run 2 recorded
    without a stack (as before stacks were stored)."""
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    engine = db.make_engine(url)
    db.migrate(engine)
    recorded = stack.current(native_filter=False).as_dict()
    config = build_config(preset="quick", overrides={**TINY, "seed": 5}).model_dump(mode="json")
    sessions = db.session_factory(engine)
    try:
        with sessions() as session:
            stacked = db.create_run(session, config=config, seed=5, name="stacked", stack=recorded)
            db.create_run(session, config=config, seed=6, name="old")
            session.add(
                db.GenerationStat(
                    run_id=stacked,
                    generation=0,
                    best=0.25,
                    mean=0.1,
                    std=0.05,
                    best_so_far=0.25,
                    evaluations=8,
                    wall_seconds=1.0,
                )
            )
            db.set_run_waiting(session, stacked, WAITING)
            session.commit()
    finally:
        engine.dispose()
    return url, recorded


def _out(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(list(argv)) == 0
    return capsys.readouterr().out


def test_the_table_shows_the_fingerprint_or_unknown_and_the_waiting_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url, recorded = _database(tmp_path)
    lines = _out(capsys, "runs", "--db", url).splitlines()
    header, first, note, second = lines
    assert header.split() == [
        "id", "state", "gen", "evaluations", "best", "seed", "study", "condition", "physics",
        "started", "elapsed", "name",
    ]  # fmt: skip
    # Never started: no generation yet (not -1), no start, no elapsed time.
    assert first.split() == [
        "1", "queued", "-", "0", "0.2500", "5", "-", "-", recorded["fingerprint"], "-", "-",
        "stacked",
    ]  # fmt: skip
    assert second.split()[-4:] == ["unknown", "-", "-", "old"]
    assert second.split()[4] == "-"  # no completed generation: no best yet
    assert note.strip() == f"waiting: {WAITING}"  # one line, under its run
    # The column lines up: each value starts where its header does.
    column = header.index("physics")
    assert first[column:].startswith(recorded["fingerprint"])
    assert second[column:].startswith("unknown ")


def test_json_lists_each_run_with_its_stack_fingerprint_and_waiting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url, recorded = _database(tmp_path)
    runs = json.loads(_out(capsys, "runs", "--json", "--db", url))
    assert [r["id"] for r in runs] == [1, 2]
    stacked, old = runs
    assert stacked["stack"] == recorded and stacked["stack"]["packages"]["mujoco"]
    assert stacked["fingerprint"] == recorded["fingerprint"]
    assert stacked["waiting"] == WAITING
    assert (old["stack"], old["fingerprint"], old["waiting"]) == (None, "unknown", None)
    assert stacked["best_so_far"] == 0.25 and old["best_so_far"] is None
    assert (stacked["generation"], stacked["evaluations"]) == (-1, 0)  # as its row says
    assert (stacked["name"], stacked["status"], stacked["seed"]) == ("stacked", "queued", 5)
    assert {"created_at", "started_at", "finished_at", "study_id", "condition"} <= set(old)
    assert datetime.fromisoformat(old["created_at"]).tzinfo is not None
    assert old["started_at"] is None and old["finished_at"] is None


def test_json_of_an_empty_database_is_an_empty_list(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"sqlite:///{tmp_path / 'empty.sqlite'}"
    engine = db.make_engine(url)
    db.migrate(engine)
    engine.dispose()
    assert json.loads(_out(capsys, "runs", "--json", "--db", url)) == []
    assert _out(capsys, "runs", "--db", url).startswith("no runs yet")


def _claimed(url: str, run_id: int, *, ttl: float, released: bool = False) -> None:
    """Run ``run_id`` as a coordinator leaves it: claimed (``running``, started), its lease
    live for ``ttl`` seconds, or given back (Ctrl-C) with ``released``."""
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            assert db.claim_run(session, run_id, "host:1:x", ttl)
            if released:
                assert db.release_lease(session, run_id, "host:1:x")
            session.commit()
    finally:
        engine.dispose()


def test_a_run_nothing_drives_is_stopped_not_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url, _ = _database(tmp_path)
    _claimed(url, 1, ttl=600.0)
    _claimed(url, 2, ttl=600.0, released=True)
    runs = json.loads(_out(capsys, "runs", "--json", "--db", url))
    assert [(r["status"], r["state"]) for r in runs] == [
        ("running", "running"),
        ("running", "stopped"),  # stored as running, but its coordinator let go
    ]
    assert all(r["started_at"] is not None and r["elapsed_s"] >= 0 for r in runs)
    table = _out(capsys, "runs", "--db", url).splitlines()
    assert [line.split()[1] for line in table[1:] if not line.lstrip().startswith("waiting")] == [
        "running",
        "stopped",
    ]
    started = table[1].split()[9:11]
    assert datetime.strptime(" ".join(started), "%Y-%m-%d %H:%M")  # a readable start time


def test_status_lists_only_runs_in_that_state(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url, _ = _database(tmp_path)
    _claimed(url, 2, ttl=600.0, released=True)
    stopped = json.loads(_out(capsys, "runs", "--json", "--status", "stopped", "--db", url))
    assert [r["id"] for r in stopped] == [2]
    queued = _out(capsys, "runs", "--status", "queued", "--db", url).splitlines()
    assert [line.split()[0] for line in queued[1:] if not line.lstrip().startswith("w")] == ["1"]
    assert _out(capsys, "runs", "--status", "finished", "--db", url).strip() == "no finished runs"


def test_status_refuses_a_state_that_does_not_exist(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url, _ = _database(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["runs", "--status", "paused", "--db", url])
    assert exit_.value.code == 2
    assert "invalid choice: 'paused'" in capsys.readouterr().err
