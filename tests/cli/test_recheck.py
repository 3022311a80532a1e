"""``robofarm recheck``: a run's winners run again, under its physics and under paper."""

from __future__ import annotations

import json
from pathlib import Path

from robofarm import db, robot
from robofarm.worker import evaluate_genome, get_preset
from tests.conftest import run_cli

_TINY = [
    "--set", "population_size=4", "--set", "offspring_size=4", "--set", "tournament_size=2",
    "--set", "learning_budget=2", "--set", "generations=1", "--set", "duration=1",
]  # fmt: skip


def _best_learned(url: str) -> robot.Genome:
    """Run 1's best robot with the controller it learned, read from the database."""
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            row = db.best_robots(session, 1, limit=1)[0]
    finally:
        engine.dispose()
    return robot.with_parameters(robot.loads(row.genome), list(row.learned_params or ()))


def test_recheck_gives_the_recorded_fitness_back_and_the_paper_trial(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    made = run_cli("run", "--preset", "quick", "--local", "--seed", "2", *_TINY, "--db", url)
    assert made.returncode == 0, made.stderr
    done = run_cli("recheck", "1", "--top", "3", "--json", "--db", url)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["physics"] == "fast" and report["reference"] == "paper"
    assert report["all_reproduced"] is True
    robots = report["robots"]
    assert [r["rank"] for r in robots] == [1, 2, 3]
    assert [r["recorded"] for r in robots] == sorted((r["recorded"] for r in robots), reverse=True)
    assert all(r["again"] == r["recorded"] for r in robots)
    assert sorted(r["reference_rank"] for r in robots) == [1, 2, 3]
    best = json.loads(run_cli("recheck", "1", "--top", "1", "--json", "--db", url).stdout)
    assert best["robots"][0]["reference"] == robots[0]["reference"]
    # The reference figure is the learned robot's own paper trial.
    learned = _best_learned(url)
    paper = evaluate_genome(learned, get_preset("paper").with_duration(1.0)).fitness
    assert robots[0]["reference"] == paper
    text = run_cli("recheck", "1", "--top", "2", "--db", url)
    assert "recorded fitness reproduced: yes, every robot" in text.stdout


def test_a_run_on_the_v1_physics_still_reproduces_and_keeps_its_terrain(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'v1.sqlite'}"
    sets = [*_TINY, "--set", "physics=fast-v1"]
    made = run_cli("run", "--preset", "quick", "--local", "--seed", "3", *sets, "--db", url)
    assert made.returncode == 0, made.stderr
    report = json.loads(run_cli("recheck", "1", "--top", "2", "--json", "--db", url).stdout)
    assert report["physics"] == "fast-v1" and report["all_reproduced"] is True
    flat = f"sqlite:///{tmp_path / 'flat.sqlite'}"
    sets = [*_TINY, "--set", "terrain=flat"]
    made = run_cli("run", "--preset", "quick", "--local", "--seed", "3", *sets, "--db", flat)
    assert made.returncode == 0, made.stderr
    report = json.loads(run_cli("recheck", "1", "--top", "2", "--json", "--db", flat).stdout)
    assert report["all_reproduced"] is True
    learned = _best_learned(flat)
    paper_flat = get_preset("paper").with_duration(1.0).with_terrain("flat")
    assert report["robots"][0]["reference"] == evaluate_genome(learned, paper_flat).fitness


def test_recheck_refuses_an_unknown_run_and_a_bad_top(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'empty.sqlite'}"
    assert run_cli("run", "--queue-only", "--db", url).returncode == 0  # run 1, no robots yet
    missing = run_cli("recheck", "7", "--db", url)
    assert missing.returncode == 2
    assert missing.stderr.strip() == f"robofarm: error: run 7: no such run in {url}"
    zero = run_cli("recheck", "1", "--top", "0", "--db", url)
    assert zero.returncode == 2 and "--top" in zero.stderr
