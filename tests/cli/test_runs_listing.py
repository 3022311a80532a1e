"""``robofarm runs``: the table and ``--json`` show each run's physics, its stack's
fingerprint (``unknown`` for a run recorded without one), and why a run is waiting."""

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
    assert header.split()[-2:] == ["physics", "name"]
    assert first.split()[-2:] == [recorded["fingerprint"], "stacked"]
    assert second.split()[-2:] == ["unknown", "old"]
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
