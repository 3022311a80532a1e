"""The paper's robots figure: what the search found, early and late, in each condition.

For each condition, its best run (the highest final best-so-far; the lower id on a tie),
and in it the best robot found by 0 %, 10 % and 100 % of the search, counted in function
evaluations as the paper's curves are: the best robot born in a generation up to the first
one whose evaluations reach that share of the run's. Each is drawn standing at its start
under its run's physics (``worker.render``), in a grid of conditions by fractions, as PNG.

Drawing needs OpenGL and the ``render`` extra; where either is missing the report is
written without this figure and says why (``RenderError``), since the numbers and curves
do not depend on it.
"""

from __future__ import annotations

import io
import tempfile
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from sqlalchemy import URL, select

from robofarm import db, robot
from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import RunData
from robofarm.coordinator.stored import StoredTrial, stored_trial
from robofarm.worker.render import RenderError, View, render_still
from robofarm.worker.simulation import simulator_for

__all__ = ["FRACTIONS", "ROBOTS_FILE", "Pick", "pick_robots", "robots_figure"]

ROBOTS_FILE: Final = "robots.png"
FRACTIONS: Final = (0.0, 0.1, 1.0)
PANEL: Final = View(width=320, height=240)
_LABEL_WIDTH, _HEADER, _CAPTION, _GAP = 230, 28, 34, 8


@dataclass(frozen=True, slots=True, kw_only=True)
class Pick:
    """One panel: the best robot of ``run_id`` by ``fraction`` of its search."""

    fraction: float
    run_id: int
    robot_id: int
    generation: int
    fitness: float
    trial: StoredTrial


def _generation_at(run: RunData, fraction: float) -> int:
    """The first generation whose evaluations reach ``fraction`` of the run's last."""
    target = fraction * float(run.evaluations[-1])
    index = int(np.searchsorted(run.evaluations, target, side="left"))
    return int(run.generation[min(index, len(run.generation) - 1)])


def pick_robots(url: str | URL | None, conditions: Sequence[Condition]) -> list[list[Pick]]:
    """For each condition (in order), its picks at ``FRACTIONS``, read from the database."""
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            rows: list[list[Pick]] = []
            for condition in conditions:
                best = max(condition.runs, key=lambda r: (float(r.best_so_far[-1]), -r.id))
                picks = []
                for fraction in FRACTIONS:
                    generation = _generation_at(best, fraction)
                    robot_id = session.execute(
                        select(db.Robot.robot_id)
                        .where(
                            db.Robot.run_id == best.id,
                            db.Robot.status == "done",
                            db.Robot.generation <= generation,
                        )
                        .order_by(db.Robot.fitness.desc(), db.Robot.robot_id)
                        .limit(1)
                    ).scalar_one_or_none()
                    row = None if robot_id is None else db.get_robot(session, best.id, robot_id)
                    if row is None or row.fitness is None:
                        continue
                    picks.append(
                        Pick(
                            fraction=fraction,
                            run_id=best.id,
                            robot_id=row.robot_id,
                            generation=row.generation,
                            fitness=row.fitness,
                            trial=stored_trial(best.config, row),
                        )
                    )
                rows.append(picks)
    finally:
        engine.dispose()
    return rows


def robots_figure(conditions: Sequence[Condition], picks: Sequence[Sequence[Pick]]) -> bytes:
    """The PNG: a row per condition, a column per fraction, each panel captioned with its
    run, robot, generation and fitness. Raises ``RenderError`` where nothing can be drawn."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:
        raise RenderError(
            "the robots figure needs the render extra: "
            "pip install -c requirements.lock -e '.[render]'"
        ) from None
    width = _LABEL_WIDTH + len(FRACTIONS) * (PANEL.width + _GAP)
    height = _HEADER + len(conditions) * (PANEL.height + _CAPTION + _GAP)
    sheet = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for column, fraction in enumerate(FRACTIONS):
        x = _LABEL_WIDTH + column * (PANEL.width + _GAP)
        draw.text((x, 8), f"best by {fraction * 100:g} % of the search", fill="black", font=font)
    with tempfile.TemporaryDirectory(prefix="robofarm-report-") as tmp:
        for line, (condition, row) in enumerate(zip(conditions, picks, strict=True)):
            y = _HEADER + line * (PANEL.height + _CAPTION + _GAP)
            label = "\n".join(textwrap.wrap(condition.label, 34))
            draw.multiline_text((8, y + 8), label, fill="black", font=font)
            for pick in row:
                x = _LABEL_WIDTH + FRACTIONS.index(pick.fraction) * (PANEL.width + _GAP)
                sim = simulator_for(robot.develop(pick.trial.genome), pick.trial.preset)
                still = render_still(sim, out=Path(tmp) / "panel.png", view=PANEL)
                with Image.open(still.path) as panel:
                    sheet.paste(panel.convert("RGB"), (x, y))
                caption = (
                    f"run {pick.run_id}, robot {pick.robot_id} (generation {pick.generation})\n"
                    f"fitness {pick.fitness:.3f} m"
                )
                draw.multiline_text((x, y + PANEL.height + 4), caption, fill="black", font=font)
    out = io.BytesIO()
    sheet.save(out, format="PNG")
    return out.getvalue()
