"""A run recorded under other physics is never evaluated here: ``resume`` refuses it
(exit 2, naming each package that differs), a coordinator that evaluates in-process leaves
it for a farm node of its physics, and ``recheck`` reports other physics as such."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from sqlalchemy import update

from robofarm import db
from robofarm.db.models import Run
from robofarm.worker.stack import current
from tests.conftest import run_cli, run_row_at

_TINY = [
    "--set", "population_size=4", "--set", "offspring_size=4", "--set", "tournament_size=2",
    "--set", "learning_budget=2", "--set", "generations=1", "--set", "duration=1",
]  # fmt: skip
HERE = current(native_filter=False)
OTHER = replace(
    HERE, packages=tuple((n, "4.2.0" if n == "mujoco" else v) for n, v in HERE.packages)
)
MUJOCO = dict(HERE.packages)["mujoco"]


def _recorded_under_other_physics(url: str, run_id: int) -> None:
    engine = db.make_engine(url)
    try:
        with engine.begin() as conn:
            values = {"stack": OTHER.as_dict(), "fingerprint": OTHER.fingerprint}
            conn.execute(update(Run).where(Run.id == run_id).values(**values))
    finally:
        engine.dispose()


def test_resume_refuses_and_a_local_coordinator_leaves_it(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    made = run_cli("run", "--preset", "quick", "--queue-only", *_TINY, "--db", url)
    assert made.returncode == 0, made.stderr
    assert run_row_at(url, 1).fingerprint == HERE.fingerprint  # recorded at creation
    _recorded_under_other_physics(url, 1)

    resumed = run_cli("resume", "1", "--local", "--db", url)
    assert resumed.returncode == 2, resumed.stderr
    assert "Traceback" not in resumed.stderr
    assert f"mujoco 4.2.0 -> {MUJOCO}" in resumed.stderr
    assert OTHER.fingerprint in resumed.stderr and HERE.fingerprint in resumed.stderr

    served = run_cli("coordinator", "--local", "--once", "--db", url, timeout=120)
    assert served.returncode == 0, served.stderr
    assert served.stderr.count("left for a farm node with its physics") == 1
    run = run_row_at(url, 1)
    assert (run.status, run.generation, run.evaluations) == ("queued", -1, 0)


def test_recheck_of_a_run_under_other_physics_says_so(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    made = run_cli("run", "--preset", "quick", "--local", "--seed", "2", *_TINY, "--db", url)
    assert made.returncode == 0, made.stderr
    same = json.loads(run_cli("recheck", "1", "--top", "2", "--json", "--db", url).stdout)
    assert same["other_physics"] is None and same["all_reproduced"] is True
    _recorded_under_other_physics(url, 1)
    report = json.loads(run_cli("recheck", "1", "--top", "2", "--json", "--db", url).stdout)
    assert f"mujoco 4.2.0 -> {MUJOCO}" in report["other_physics"]
    assert report["run_physics"] == OTHER.fingerprint
    assert report["this_physics"] == HERE.fingerprint
