"""Queries only the API makes, over ``db``'s query functions and tables.

``db.run_progress`` counts robots; the figures a client shows next to it (live
evaluations, best so far including robots just back, the latest diversity) are derived
here the way ``coordinator.runner`` computes its ``Progress``, so ``robofarm run``'s bar
and ``GET /runs/{id}`` agree.
"""

from __future__ import annotations

from dataclasses import asdict

from sqlalchemy import func, select
from sqlalchemy.orm import Session

import db
from api.schemas import RunProgress
from coordinator.config import RunConfig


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


def _latest_diversity(session: Session, run_id: int) -> tuple[int, float] | None:
    """(generation, diversity) of the newest generation whose diversity is written: it is
    computed off the coordinator's path, so it may lag a generation behind."""
    row = session.execute(
        select(db.GenerationStat.generation, db.GenerationStat.diversity)
        .where(db.GenerationStat.run_id == run_id, db.GenerationStat.diversity.is_not(None))
        .order_by(db.GenerationStat.generation.desc())
        .limit(1)
    ).one_or_none()
    if row is None or row.diversity is None:
        return None
    return int(row.generation), float(row.diversity)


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
