"""A stored robot as it was evaluated: its genome, its controller and its run's physics.

Every picture of a stored robot (``robofarm render --run``, the API's media, the report's
robots figure) must show the trial that gave it its fitness, so all of them read it here:
the run config's ``physics``, ``duration`` and ``terrain`` (as ``robofarm recheck`` does)
and the learned parameters where learning ran, else the genome's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from robofarm import robot
from robofarm.db import RobotRow
from robofarm.worker.presets import PhysicsPreset, get_preset

__all__ = ["StoredTrial", "run_preset", "stored_trial"]


@dataclass(frozen=True, slots=True, kw_only=True)
class StoredTrial:
    genome: robot.Genome
    params: tuple[float, ...]
    preset: PhysicsPreset
    learned: bool


def run_preset(config: Mapping[str, Any]) -> PhysicsPreset:
    """The physics a run evaluated with: its preset at its duration on its terrain (runs
    recorded before terrains existed ran on the rough corridor)."""
    preset = get_preset(str(config["physics"])).with_duration(float(config["duration"]))
    return preset.with_terrain(str(config.get("terrain", "rough")))


def stored_trial(config: Mapping[str, Any], row: RobotRow) -> StoredTrial:
    genome = robot.loads(row.genome)
    learned = row.learned_params is not None
    params = tuple(row.learned_params) if row.learned_params is not None else None
    return StoredTrial(
        genome=genome,
        params=params if params is not None else tuple(robot.parameters(genome)),
        preset=run_preset(config),
        learned=learned,
    )


def load_stored(url: str | None, run_id: int, robot_id: int) -> tuple[StoredTrial, float | None]:
    """Robot ``robot_id`` of run ``run_id`` in the database at ``url``, with its recorded
    fitness; ``ValueError`` naming ``--db``, ``--run`` or ``--robot`` when it is not there
    (a SQLite path that does not exist is refused, not created empty)."""
    from robofarm import db
    from robofarm.db.naming import require_existing

    parsed = require_existing(url)
    engine = db.make_engine(url)
    try:
        db.migrate(engine)
        with db.session_factory(engine)() as session:
            run = db.get_run(session, run_id)
            if run is None:
                shown = parsed.render_as_string(hide_password=True)
                raise ValueError(f"--run: run {run_id}: no such run in {shown}")
            row = db.get_robot(session, run_id, robot_id)
    finally:
        engine.dispose()
    if row is None:
        raise ValueError(f"--robot: run {run_id} has no robot {robot_id}")
    return stored_trial(run.config, row), row.fitness
