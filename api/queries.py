"""Queries only the API makes, over ``db``'s query functions and tables.

``db.run_progress`` counts robots; the figures a client shows next to it (live
evaluations, best so far including robots just back, the latest diversity) are derived
here the way ``coordinator.runner`` computes its ``Progress``, so ``robofarm run``'s bar
and ``GET /runs/{id}`` agree. A robot's response bodies are built here too, from its row:
its genome parsed, the learned genome, lineage, learning curve and MJCF.
"""

from __future__ import annotations

import functools
import json
from dataclasses import asdict
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from robofarm import db, robot
from robofarm.api.schemas import Ancestor, RobotDetail, RobotPublic, RunProgress, SamplePublic
from robofarm.coordinator.config import RunConfig
from robofarm.worker.model import mjcf
from robofarm.worker.presets import get_preset


class RunEndedError(ValueError):
    """The run already ended (finished, failed or cancelled): there is nothing to cancel."""


def progress(session: Session, run: db.RunRow) -> RunProgress:
    """``run``'s progress: completed generations from its row, the current one's robots
    from the robots table, counted the same way as the coordinator's progress bar."""
    config = RunConfig.model_validate(run.config)
    counts = db.run_progress(session, run.id)
    completed: int = counts["generation"]
    current: int = counts["current_generation"]
    robots = counts["robots"]
    back = int(robots["done"]) + int(robots["failed"])
    evaluating = current > completed
    live = int(counts["evaluations"]) + (back * config.learning_budget if evaluating else 0)
    maximum = config.evaluations_after(config.last_generation)
    diversity = _latest_diversity(session, run.id)
    best = [
        value
        for value in (
            _best_so_far(session, run.id, completed) if completed >= 0 else None,
            _best_of(session, run.id, current) if evaluating else None,
        )
        if value is not None
    ]
    figures = {
        "coordinator": run.lease_owner,
        "last_generation": config.last_generation,
        "current_generation": current,
        "max_evaluations": maximum,
        "live_evaluations": live,
        "fraction_done": min(1.0, live / maximum),
        "best_so_far": max(best) if best else None,
        "diversity": None if diversity is None else diversity[1],
        "diversity_paper": None if diversity is None else diversity[2],
        "diversity_generation": None if diversity is None else diversity[0],
        "robots_done": back,
        "robots_failed": int(robots["failed"]),
        "robots_total": config.population_size if current == 0 else config.offspring_size,
    }
    return RunProgress.model_validate({**asdict(run), **figures})


def cancel(session: Session, run_id: int) -> None:
    """Mark the run cancelled as ``robofarm cancel`` does (``db.cancel_run``: one
    conditional update, so a run finishing at that moment is never overwritten; its
    coordinator's next lease renewal fails and it cancels its tasks). The caller commits.
    Raises ``db.NotFoundError`` or ``RunEndedError``.
    """
    try:
        ended = db.cancel_run(session, run_id)
    except db.NotFoundError:
        raise db.NotFoundError(f"run {run_id}: no such run") from None
    if ended is not None:
        raise RunEndedError(f"run {run_id}: is already {ended}")


def robot_public(row: db.RobotRow) -> RobotPublic:
    """The robot with its genome parsed: the text stored is the exact JSON the coordinator
    wrote, so this is that same document."""
    learned = None
    if row.learned_params is not None:
        learned = _learned_genome(row.genome, tuple(row.learned_params))
    return RobotPublic.model_validate(
        {**asdict(row), "genome": _parsed(row.genome), "learned_genome": learned}
    )


# A robot's genome documents are pure functions of its stored text (and learned params):
# parsed once for the many requests that show the same robots (a live run's best five, on
# every dashboard's every refresh). The dicts are shared between answers: never mutated.
@functools.lru_cache(maxsize=2048)
def _parsed(genome: str) -> dict[str, Any]:
    document: dict[str, Any] = json.loads(genome)
    return document


@functools.lru_cache(maxsize=2048)
def _learned_genome(genome: str, params: tuple[float, ...]) -> dict[str, Any]:
    return robot.to_dict(robot.with_parameters(robot.loads(genome), list(params)))


def robot_detail(session: Session, row: db.RobotRow) -> RobotDetail:
    """``robot_public`` with the robot's lineage and the generations it survived."""
    lineage = db.robot_lineage(session, row.run_id, row.robot_id)
    return RobotDetail.model_validate(
        {
            **robot_public(row).model_dump(),
            "lineage": [Ancestor.model_validate(a, from_attributes=True) for a in lineage],
            "survived": db.survived_generations(session, row.run_id, row.robot_id),
        }
    )


def learning_curve(session: Session, row: db.RobotRow) -> list[SamplePublic]:
    """The robot's samples in order with the running best, the curve a learner is judged
    by: the robot's fitness is its best sample, so the last ``best_so_far`` is it."""
    curve: list[SamplePublic] = []
    best = float("-inf")
    for sample in db.robot_samples(session, row.run_id, row.robot_id):
        best = max(best, sample.fitness)
        curve.append(
            SamplePublic(
                idx=sample.idx,
                params=list(sample.params),
                fitness=sample.fitness,
                best_so_far=best,
                zeroed_by=sample.zeroed_by,
            )
        )
    return curve


def robot_mjcf(run: db.RunRow, row: db.RobotRow) -> str:
    """The robot standing at its start on the terrain, under the run's physics preset (its
    integrator and timestep), as MJCF for MuJoCo's viewer: ``robofarm mjcf`` of its genome.

    The file holds the body only: the sine controller is applied by robofarm's simulation
    loop, not stored in the model, so the learned genome gives the very same file (the
    controller parameters change no geometry) and there is one MJCF per robot.
    """
    config = RunConfig.model_validate(run.config)
    return mjcf(robot.develop(robot.loads(row.genome)), get_preset(config.physics))


def _latest_diversity(session: Session, run_id: int) -> tuple[int, float, float | None] | None:
    """(generation, zss diversity, paper diversity) of the newest generation whose
    diversity is written: it is computed off the coordinator's path, so it may lag a
    generation behind. Both measures are written together; the paper's is None only for a
    generation recorded before it was stored."""
    stat = db.GenerationStat
    row = session.execute(
        select(stat.generation, stat.diversity, stat.diversity_paper)
        .where(stat.run_id == run_id, stat.diversity.is_not(None))
        .order_by(stat.generation.desc())
        .limit(1)
    ).one_or_none()
    if row is None or row.diversity is None:
        return None
    paper = None if row.diversity_paper is None else float(row.diversity_paper)
    return int(row.generation), float(row.diversity), paper


def _best_so_far(session: Session, run_id: int, generation: int) -> float | None:
    value = session.execute(
        select(db.GenerationStat.best_so_far).where(
            db.GenerationStat.run_id == run_id, db.GenerationStat.generation == generation
        )
    ).scalar_one_or_none()
    return None if value is None else float(value)


def _best_of(session: Session, run_id: int, generation: int) -> float | None:
    """The best result back so far in a generation still being evaluated (failed robots
    count with the fitness they were given, as in the coordinator's best so far)."""
    value = session.execute(
        select(func.max(db.Robot.fitness)).where(
            db.Robot.run_id == run_id,
            db.Robot.generation == generation,
            db.Robot.status != "pending",
        )
    ).scalar_one()
    return None if value is None else float(value)
