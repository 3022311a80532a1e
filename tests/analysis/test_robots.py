"""The report's robots figure: which robots it picks, a PNG of them framed to fill their
panels, or a reason."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from robofarm import db, robot
from robofarm.analysis import group_conditions, load_dataset
from robofarm.analysis.robots import FRACTIONS, PANEL, pick_robots, portrait, robots_figure
from robofarm.robot import Brick, Core, Genome, Hinge
from robofarm.worker.presets import FAST
from robofarm.worker.simulation import simulator_for
from tests.analysis.conftest import SEEDS

TINY = Genome(core=Core(front=Hinge(front=Brick()), back=Hinge(front=Brick())))


def test_each_condition_shows_its_best_runs_best_robot_so_far(study_url: str) -> None:
    conditions = group_conditions(load_dataset(study_url).runs)
    picks = pick_robots(study_url, conditions)
    engine = db.make_engine(study_url)
    with db.session_factory(engine)() as session:
        for condition, row in zip(conditions, picks, strict=True):
            best = max(condition.runs, key=lambda r: (float(r.best_so_far[-1]), -r.id))
            assert [p.fraction for p in row] == list(FRACTIONS)
            assert {p.run_id for p in row} == {best.id}
            # 100 %: the run's best robot; 0 %: the best of generation 0
            assert row[-1].fitness == float(best.best_so_far[-1])
            assert row[0].generation == 0 and row[0].fitness == float(best.best[0])
            top = db.best_robots(session, best.id, limit=1)[0]
            assert row[-1].robot_id == top.robot_id
            assert row[0].fitness <= row[1].fitness <= row[2].fitness
    engine.dispose()
    assert len(conditions) == 2 and len(SEEDS) == 2


def test_the_figure_is_a_grid_of_conditions_by_fractions(study_url: str) -> None:
    conditions = group_conditions(load_dataset(study_url).runs)
    png = robots_figure(conditions, pick_robots(study_url, conditions))
    sheet = iio.imread(png, extension=".png")
    assert sheet.shape[0] > 2 * PANEL.height and sheet.shape[1] > 3 * PANEL.width
    # each panel holds a drawing, not the white page
    assert np.mean(sheet < 200) > 0.3


def test_a_report_without_gl_is_written_without_the_figure_and_says_why(
    study_url: str, tmp_path: Path
) -> None:
    out = tmp_path / "r"
    done = subprocess.run(
        [sys.executable, "-m", "robofarm", "report", "--db", study_url, "--out", str(out)],
        env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "bogus"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "robots.png not drawn: cannot render: MUJOCO_GL='bogus'" in done.stderr
    assert (out / "summary.md").is_file() and not (out / "robots.png").exists()


@pytest.mark.parametrize("genome", [Genome(core=Core()), TINY], ids=["core alone", "tiny"])
def test_a_panel_frames_the_robot_not_the_sky(genome: Genome) -> None:
    sim = simulator_for(robot.develop(genome), FAST)
    picture = portrait(sim, PANEL).astype(int)
    assert picture.shape == (PANEL.height, PANEL.width, 3)
    model = sim.robot.model
    model.geom_rgba[model.geom_bodyid != 0, 3] = 0.0  # the robot invisible: the scene alone
    scene = portrait(sim, PANEL).astype(int)
    robot_pixels = np.any(np.abs(picture - scene) > 30, axis=2)
    rows, cols = np.nonzero(robot_pixels)
    height = (rows.max() - rows.min() + 1) / PANEL.height
    width = (cols.max() - cols.min() + 1) / PANEL.width
    assert height > 0.4 and width > 0.3 and height * width > 0.2  # a portrait, not a speck
    # in the middle, and the ground behind it: no sky (MuJoCo's black) along the top edge
    assert (
        abs(rows.mean() / PANEL.height - 0.5) < 0.2 and abs(cols.mean() / PANEL.width - 0.5) < 0.2
    )
    assert np.mean(scene[0].max(axis=1) < 20) < 0.05
