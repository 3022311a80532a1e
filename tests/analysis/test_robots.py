"""The report's robots figure: which robots it picks, and a PNG of them, or a reason."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from robofarm import db
from robofarm.analysis import group_conditions, load_dataset
from robofarm.analysis.robots import FRACTIONS, PANEL, pick_robots, robots_figure
from tests.analysis.conftest import SEEDS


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
