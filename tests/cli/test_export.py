"""``robofarm export``: a stored robot as a genome file that ``evaluate`` scores exactly as
the run did; and no command writes over an output file without ``--force``."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from robofarm import db, robot
from robofarm.cli import main
from robofarm.coordinator.stored import run_preset
from tests.conftest import TINY, robofarm_command, run_cli


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A tiny run driven to its end here: run 1 of the database at the returned URL."""
    url = f"sqlite:///{tmp_path_factory.mktemp('export') / 'r.sqlite'}"
    sets = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]
    made = run_cli("run", "--local", "--json", "--seed", "5", "--db", url, *sets)
    assert made.returncode == 0, made.stderr
    return url


def _best(url: str) -> tuple[db.RobotRow, dict[str, object]]:
    engine = db.make_engine(url)
    with db.session_factory(engine)() as session:
        best = db.best_robots(session, 1, limit=1)[0]
        run = db.get_run(session, 1)
        assert run is not None
        config = run.config
    engine.dispose()
    return best, config


def test_an_exported_robot_evaluates_to_its_stored_fitness(
    finished_run: str, tmp_path: Path
) -> None:
    best, config = _best(finished_run)
    assert best.learned_params is not None and best.fitness
    out = tmp_path / "best.json"
    exported = run_cli("export", "1", str(best.robot_id), "--out", str(out), "--db", finished_run)
    assert exported.returncode == 0, exported.stderr
    genome = robot.loads(out.read_text())
    assert robot.parameters(genome) == tuple(best.learned_params)
    preset = run_preset(config)
    flags = f"--preset {preset.name} --duration {preset.duration:g} --terrain {preset.terrain}"
    assert flags in exported.stderr  # the command that scores it again, printed with it
    evaluated = run_cli("evaluate", str(out), *flags.split(), "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    assert json.loads(evaluated.stdout)["fitness"] == best.fitness


def test_export_without_out_prints_the_genome(finished_run: str) -> None:
    best, _ = _best(finished_run)
    shown = run_cli("export", "1", str(best.robot_id), "--db", finished_run)
    assert shown.returncode == 0, shown.stderr
    assert robot.parameters(robot.loads(shown.stdout)) == tuple(best.learned_params or ())


def test_export_names_a_missing_robot(
    finished_run: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", "1", "999", "--db", finished_run]) == 2
    assert capsys.readouterr().err == "robofarm: error: ROBOT: run 1 has no robot 999\n"


def test_export_does_not_overwrite_without_force(
    finished_run: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine.json"
    out.write_text("precious")
    assert main(["export", "1", "1", "--out", str(out), "--db", finished_run]) == 2
    assert capsys.readouterr().err == (
        f"robofarm: error: --out: {out} exists; add --force to overwrite it\n"
    )
    assert out.read_text() == "precious"
    assert main(["export", "1", "1", "--out", str(out), "--force", "--db", finished_run]) == 0
    assert robot.loads(out.read_text())


@pytest.mark.parametrize("flag", ["--out", "--video"])
def test_render_does_not_overwrite_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str
) -> None:
    genome = tmp_path / "robot.json"
    genome.write_text(robot.dumps(robot.Genome(core=robot.Core(front=robot.Hinge()))))
    existing = tmp_path / ("shot.png" if flag == "--out" else "gait.mp4")
    existing.write_text("precious")
    assert main(["render", str(genome), flag, str(existing)]) == 2
    assert capsys.readouterr().err == (
        f"robofarm: error: {flag}: {existing} exists; add --force to overwrite it\n"
    )
    assert existing.read_text() == "precious"


def test_render_does_not_overwrite_the_default_still(tmp_path: Path) -> None:
    genome = tmp_path / "robot.json"
    genome.write_text(robot.dumps(robot.Genome(core=robot.Core(front=robot.Hinge()))))
    (tmp_path / "robot.png").write_text("precious")
    refused = subprocess.run(
        [*robofarm_command(), "render", str(genome), "--size", "160x120"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert refused.returncode == 2
    assert "--out: robot.png exists; add --force" in refused.stderr
    assert (tmp_path / "robot.png").read_text() == "precious"
