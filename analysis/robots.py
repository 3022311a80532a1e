"""The paper's robots figure: what the search found, early and late, in each condition.

For each condition, its best run (the highest final best-so-far; the lower id on a tie),
and in it the best robot found by 0 %, 10 % and 100 % of the search, counted in function
evaluations as the paper's curves are: the best robot born in a generation up to the first
one whose evaluations reach that share of the run's. Each is drawn standing at its start
under its run's physics, in a grid of conditions by fractions, as PNG.

A panel is a portrait of the body, not of the walk: the camera looks at the centre of the
robot's bounding box from a distance that fits the box to the picture, from above enough
that the ground is behind it. ``worker.render``'s tracking camera, made for videos, keeps
a floor distance for any robot and looks along the ground at the core, so a small robot
came out as a speck under a band of sky.

Drawing needs OpenGL and the ``render`` extra; where either is missing the report is
written without this figure and says why (``RenderError``), since the numbers and curves
do not depend on it.
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt
from sqlalchemy import URL, select

from robofarm import db, robot
from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import RunData
from robofarm.coordinator.stored import StoredTrial, stored_trial
from robofarm.worker.render import RenderError, View, make_renderer, start_data
from robofarm.worker.simulation import Simulator, simulator_for

__all__ = ["FRACTIONS", "ROBOTS_FILE", "Pick", "pick_robots", "portrait", "robots_figure"]

ROBOTS_FILE: Final = "robots.png"
FRACTIONS: Final = (0.0, 0.1, 1.0)
PANEL: Final = View(width=320, height=240)
_LABEL_WIDTH, _HEADER, _CAPTION, _GAP = 230, 28, 34, 8
_AZIMUTH: Final = 45.0
"""Degrees: looking towards +x and +y, over the terrain. A robot starts 1 m from the -x
edge of its ground (the terrain lies ahead of it), so the videos' tracking camera (135)
looks past that edge into the empty sky."""
_ELEVATION: Final = -40.0
"""Degrees below the horizon: with half the field of view (22.5) the picture's top edge
still points down, at the ground a few robot lengths behind the robot."""
_MARGIN: Final = 1.1
"""The robot's bounding sphere, widened by this, spans the picture's height."""


def _robot_box(
    model: mujoco.MjModel, data: mujoco.MjData, core: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The lower and upper corners of the robot's geoms' box in the world, from MuJoCo's own
    box of each geom (``geom_aabb``, in the geom's frame) turned by its pose: the terrain
    (geoms of the world body) left out; a body of no geom is a point at its core."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    corners = []
    for geom in np.flatnonzero(model.geom_bodyid != 0):
        centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
        turn = data.geom_xmat[geom].reshape(3, 3)
        corners.append(data.geom_xpos[geom] + (centre + signs * half) @ turn.T)
    if not corners:
        return data.xpos[core].copy(), data.xpos[core].copy()
    points = np.concatenate(corners)
    return points.min(axis=0), points.max(axis=0)


def portrait(sim: Simulator, view: View) -> npt.NDArray[np.uint8]:
    """The robot of ``sim`` standing at its start, filling the picture (``view``'s size;
    its camera is for videos and not used): MuJoCo's free camera aimed at the centre of the
    robot's box, as far away as the field of view (``vis.global.fovy``) needs to hold the
    box's sphere. Raises ``RenderError`` without OpenGL or the ``render`` extra."""
    model = sim.robot.model
    data = start_data(sim)
    low, high = _robot_box(model, data, sim.robot.core_body)
    radius = max(float(np.linalg.norm(high - low)) / 2.0, 0.05)
    half_height = math.radians(model.vis.global_.fovy) / 2.0
    half_width = math.atan(math.tan(half_height) * view.width / view.height)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (low + high) / 2.0
    camera.distance = _MARGIN * radius / math.sin(min(half_height, half_width))
    camera.azimuth, camera.elevation = _AZIMUTH, _ELEVATION
    # MuJoCo clips what is nearer than znear times the model's extent, which the terrain
    # makes metres wide: a close camera would cut a small robot away. A visual option only.
    near = 0.2 * (camera.distance - _MARGIN * radius) / model.stat.extent
    model.vis.map.znear = min(model.vis.map.znear, near)
    renderer = make_renderer(model, view)
    try:
        renderer.update_scene(data, camera=camera)
        image: npt.NDArray[np.uint8] = renderer.render()
    finally:
        renderer.close()
    return image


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
    for line, (condition, row) in enumerate(zip(conditions, picks, strict=True)):
        y = _HEADER + line * (PANEL.height + _CAPTION + _GAP)
        label = "\n".join(textwrap.wrap(condition.label, 34))
        draw.multiline_text((8, y + 8), label, fill="black", font=font)
        for pick in row:
            x = _LABEL_WIDTH + FRACTIONS.index(pick.fraction) * (PANEL.width + _GAP)
            sim = simulator_for(robot.develop(pick.trial.genome), pick.trial.preset)
            sheet.paste(Image.fromarray(portrait(sim, PANEL)).convert("RGB"), (x, y))
            caption = (
                f"run {pick.run_id}, robot {pick.robot_id} (generation {pick.generation})\n"
                f"fitness {pick.fitness:.3f} m"
            )
            draw.multiline_text((x, y + PANEL.height + 4), caption, fill="black", font=font)
    out = io.BytesIO()
    sheet.save(out, format="PNG")
    return out.getvalue()
