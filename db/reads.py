"""The reads behind the API and users' analysis: best robots, pages of robots, a
robot's samples, lineage and surviving generations, a run's progress, and the canonical
dump two identical runs must agree on. Read-only; the caller owns the transaction (see
``robofarm.db``).
"""

from __future__ import annotations

from typing import Any, Final

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from robofarm.db._checks import _int
from robofarm.db._sql import _ROBOT_COLUMNS, AnyRow, _robot_row
from robofarm.db.errors import NotFoundError
from robofarm.db.models import ROBOT_STATUSES, GenerationStat, PopulationMember, Robot, Run, Sample
from robofarm.db.rows import RobotRow, RobotSummary, SampleRow

__all__ = [
    "best_robots",
    "dump_run",
    "list_robots",
    "robot_lineage",
    "robot_samples",
    "run_progress",
    "survived_generations",
]

_SUMMARY_COLUMNS: Final = (
    Robot.robot_id,
    Robot.parent_id,
    Robot.generation,
    Robot.status,
    Robot.fitness,
    Robot.evaluations,
)


def _summary_row(row: AnyRow) -> RobotSummary:
    return RobotSummary(**row._mapping)


def best_robots(session: Session, run_id: int, *, limit: int = 10) -> list[RobotRow]:
    """The run's best evaluated robots, best first (ties by robot_id)."""
    count = _int("limit", limit, minimum=1)
    stmt = (
        select(*_ROBOT_COLUMNS)
        .where(Robot.run_id == run_id, Robot.status == "done")
        .order_by(Robot.fitness.desc(), Robot.robot_id)
        .limit(count)
    )
    return [_robot_row(row) for row in session.execute(stmt)]


def robot_samples(session: Session, run_id: int, robot_id: int) -> list[SampleRow]:
    """A robot's learning samples in evaluation order: its learning curve."""
    stmt = (
        select(Sample.idx, Sample.params, Sample.fitness, Sample.zeroed_by)
        .where(Sample.run_id == run_id, Sample.robot_id == robot_id)
        .order_by(Sample.idx)
    )
    return [
        SampleRow(idx=idx, params=tuple(float(p) for p in params), fitness=fitness, zeroed_by=rule)
        for idx, params, fitness, rule in session.execute(stmt)
    ]


def list_robots(
    session: Session,
    run_id: int,
    *,
    generation: int | None = None,
    limit: int = 100,
    offset: int = 0,
) -> list[RobotSummary]:
    """A page of the run's robots (those born in ``generation`` if given), by robot_id,
    without genomes. Ordered by the primary key, so consecutive pages never skip or repeat
    a robot, even while a coordinator adds the next generation's."""
    count = _int("limit", limit, minimum=1)
    skip = _int("offset", offset, minimum=0)
    stmt = select(*_SUMMARY_COLUMNS).where(Robot.run_id == run_id)
    if generation is not None:
        stmt = stmt.where(Robot.generation == _int("generation", generation, minimum=0, bits=32))
    stmt = stmt.order_by(Robot.robot_id).limit(count).offset(skip)
    return [_summary_row(row) for row in session.execute(stmt)]


def robot_lineage(session: Session, run_id: int, robot_id: int) -> list[RobotSummary]:
    """The robot's ancestors, its parent first, back to a robot of the initial population.

    One primary-key lookup per ancestor instead of a recursive CTE, so it is the same code
    on SQLite and PostgreSQL and each step is an index hit. Every parent is born in an
    earlier generation than its child, so the walk takes at most the robot's generation
    many steps; ``parent_id`` is not a foreign key, so the walk stops early (with what it
    found) at a parent that is missing or not older than its child rather than loop on
    damaged rows. Raises ``NotFoundError`` if the robot is not in the run.
    """
    stmt = select(*_SUMMARY_COLUMNS).where(Robot.run_id == run_id, Robot.robot_id == robot_id)
    row = session.execute(stmt).one_or_none()
    if row is None:
        raise NotFoundError(f"robot_id: no robot {robot_id} in run {run_id}")
    child = _summary_row(row)
    lineage: list[RobotSummary] = []
    for _ in range(max(child.generation, 0)):
        if child.parent_id is None:
            break
        stmt = select(*_SUMMARY_COLUMNS).where(
            Robot.run_id == run_id, Robot.robot_id == child.parent_id
        )
        found = session.execute(stmt).one_or_none()
        if found is None:
            break
        parent = _summary_row(found)
        if parent.generation >= child.generation:
            break
        lineage.append(parent)
        child = parent
    return lineage


def survived_generations(session: Session, run_id: int, robot_id: int) -> list[int]:
    """The generations whose population (after survivor selection) held the robot, in
    order: its own birth generation only if it survived that selection, and with elitist
    selection possibly many more (``ix_population_run_id_robot_id`` serves it)."""
    stmt = (
        select(PopulationMember.generation)
        .where(PopulationMember.run_id == run_id, PopulationMember.robot_id == robot_id)
        .order_by(PopulationMember.generation)
    )
    return [int(generation) for generation in session.execute(stmt).scalars()]


def run_progress(session: Session, run_id: int) -> dict[str, Any]:
    """What the API shows for a run: its last completed generation and evaluations, and
    how many robots of the newest generation (the one being evaluated, or the last one if
    it is complete) are done, pending or failed."""
    run = session.execute(
        select(Run.status, Run.generation, Run.evaluations).where(Run.id == run_id)
    ).one_or_none()
    if run is None:
        raise NotFoundError(f"run_id: no run {run_id}")
    newest = session.execute(
        select(func.max(Robot.generation)).where(Robot.run_id == run_id)
    ).scalar_one()
    current = int(newest) if newest is not None else run.generation + 1
    counts = dict.fromkeys(ROBOT_STATUSES, 0)
    stmt = (
        select(Robot.status, func.count())
        .where(Robot.run_id == run_id, Robot.generation == current)
        .group_by(Robot.status)
    )
    for status, count in session.execute(stmt):
        counts[status] = int(count)
    return {
        "run_id": run_id,
        "status": run.status,
        "generation": run.generation,
        "evaluations": int(run.evaluations),
        "current_generation": current,
        "robots": {**counts, "total": sum(counts.values())},
    }


def dump_run(session: Session, run_id: int) -> dict[str, Any]:
    """Everything that must be identical between two runs with the same seed and config,
    as plain JSON-compatible data in a canonical order.

    Left out on purpose: the run id and name, timestamps, lease, timings, node names and
    error texts — they differ between identical runs. Raises NotFoundError for no run.
    """
    run = session.execute(
        select(Run.seed, Run.config, Run.status, Run.generation, Run.evaluations).where(
            Run.id == run_id
        )
    ).one_or_none()
    if run is None:
        raise NotFoundError(f"run_id: no run {run_id}")
    robots = session.execute(
        select(
            Robot.robot_id,
            Robot.parent_id,
            Robot.generation,
            Robot.genome,
            Robot.status,
            Robot.fitness,
            Robot.learned_params,
            Robot.evaluations,
            Robot.unstable_samples,
        )
        .where(Robot.run_id == run_id)
        .order_by(Robot.robot_id)
    ).all()
    samples = session.execute(
        select(Sample.robot_id, Sample.idx, Sample.params, Sample.fitness)
        .where(Sample.run_id == run_id)
        .order_by(Sample.robot_id, Sample.idx)
    ).all()
    members = session.execute(
        select(PopulationMember.generation, PopulationMember.rank, PopulationMember.robot_id)
        .where(PopulationMember.run_id == run_id)
        .order_by(PopulationMember.generation, PopulationMember.rank)
    ).all()
    stats = session.execute(
        select(
            GenerationStat.generation,
            GenerationStat.best,
            GenerationStat.mean,
            GenerationStat.std,
            GenerationStat.best_so_far,
            GenerationStat.diversity,
            GenerationStat.diversity_paper,
            GenerationStat.evaluations,
        )
        .where(GenerationStat.run_id == run_id)
        .order_by(GenerationStat.generation)
    ).all()
    return {
        "run": {
            "seed": int(run.seed),
            "config": run.config,
            "status": run.status,
            "generation": run.generation,
            "evaluations": int(run.evaluations),
        },
        "robots": [
            {
                "robot_id": r.robot_id,
                "parent_id": r.parent_id,
                "generation": r.generation,
                "genome": r.genome,
                "status": r.status,
                "fitness": r.fitness,
                "learned_params": None if r.learned_params is None else list(r.learned_params),
                "evaluations": r.evaluations,
                "unstable_samples": r.unstable_samples,
            }
            for r in robots
        ],
        "samples": [
            {"robot_id": s.robot_id, "idx": s.idx, "params": list(s.params), "fitness": s.fitness}
            for s in samples
        ],
        "population": [
            {"generation": m.generation, "rank": m.rank, "robot_id": m.robot_id} for m in members
        ],
        "generation_stats": [
            {
                "generation": s.generation,
                "best": s.best,
                "mean": s.mean,
                "std": s.std,
                "best_so_far": s.best_so_far,
                "diversity": s.diversity,
                "diversity_paper": s.diversity_paper,
                "evaluations": int(s.evaluations),
            }
            for s in stats
        ],
    }
