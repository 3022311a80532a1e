"""Generations: write a completed generation (its population, statistics and the run's
counters, together and idempotently), store its diversity afterwards, and read populations
and statistics back. The caller owns the transaction (see ``robofarm.db``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from sqlalchemy import and_, insert, or_, select, update
from sqlalchemy.orm import Session

from robofarm.db._checks import _float, _int
from robofarm.db._sql import (
    _ROBOT_COLUMNS,
    AnyRow,
    _require_run,
    _robot_row,
    _rowcount,
    _rows_by_id,
)
from robofarm.db.errors import NotFoundError
from robofarm.db.models import GenerationStat, PopulationMember, Robot, Run
from robofarm.db.rows import GenerationStats, GenerationStatsRow, RobotRow
from robofarm.db.types import utcnow

__all__ = [
    "generation_stats",
    "generations_missing_diversity",
    "population",
    "set_diversity",
    "write_generation",
]

_STATS_COLUMNS: Final = (
    GenerationStat.run_id,
    GenerationStat.generation,
    GenerationStat.best,
    GenerationStat.mean,
    GenerationStat.std,
    GenerationStat.best_so_far,
    GenerationStat.diversity,
    GenerationStat.diversity_paper,
    GenerationStat.evaluations,
    GenerationStat.wall_seconds,
    GenerationStat.created_at,
)

_COMPARED_STATS: Final = ("best", "mean", "std", "best_so_far")


def _stats_row(row: AnyRow) -> GenerationStatsRow:
    return GenerationStatsRow(**row._mapping)


def _members(members: object) -> list[tuple[int, int]]:
    if isinstance(members, str | bytes) or not isinstance(members, Sequence):
        raise ValueError(f"members: expected (robot_id, rank) pairs, got {type(members).__name__}")
    if not members:
        raise ValueError("members: a generation's population cannot be empty")
    pairs: list[tuple[int, int]] = []
    ids: set[int] = set()
    ranks: set[int] = set()
    for i, member in enumerate(members):
        if not isinstance(member, Sequence) or len(member) != 2:
            raise ValueError(f"members[{i}]: expected a (robot_id, rank) pair, got {member!r}")
        robot_id = _int(f"members[{i}].robot_id", member[0], minimum=0, bits=32)
        rank = _int(f"members[{i}].rank", member[1], minimum=0, bits=32)
        if robot_id in ids:
            raise ValueError(f"members[{i}]: robot {robot_id} appears twice")
        if rank in ranks:
            raise ValueError(f"members[{i}]: rank {rank} appears twice")
        ids.add(robot_id)
        ranks.add(rank)
        pairs.append((robot_id, rank))
    return pairs


def _stats_values(stats: GenerationStats) -> dict[str, float]:
    if not isinstance(stats, GenerationStats):
        raise ValueError(f"stats: expected GenerationStats, got {type(stats).__name__}")
    values = {name: _float(f"stats.{name}", getattr(stats, name)) for name in _COMPARED_STATS}
    values["wall_seconds"] = _float("stats.wall_seconds", stats.wall_seconds)
    return values


def write_generation(
    session: Session,
    run_id: int,
    generation: int,
    members: Sequence[tuple[int, int]],
    stats: GenerationStats,
    evaluations: int,
) -> bool:
    """Record a completed generation: its population (robot_id, rank; rank 0 best), its
    statistics, and the run's ``generation``/``evaluations``, together.

    ``evaluations`` is the run's total function evaluations including this generation.
    A new generation must be the run's next one (``run.generation + 1``) and its members
    must be robots of the run that have a result. Idempotent: re-writing a generation with
    the same members, best/mean/std/best_so_far and evaluations is a no-op returning False
    (``wall_seconds`` is not compared: a resumed coordinator measures its own); different
    data raises ValueError. Returns True when written.
    """
    gen = _int("generation", generation, minimum=0, bits=32)
    pairs = _members(members)
    values = _stats_values(stats)
    total = _int("evaluations", evaluations, minimum=0)
    last = _require_run(session, run_id, lock=True)

    stored = session.execute(
        select(
            GenerationStat.best,
            GenerationStat.mean,
            GenerationStat.std,
            GenerationStat.best_so_far,
            GenerationStat.evaluations,
        ).where(GenerationStat.run_id == run_id, GenerationStat.generation == gen)
    ).one_or_none()
    if stored is not None:
        differs = [name for name in _COMPARED_STATS if getattr(stored, name) != values[name]]
        if stored.evaluations != total:
            differs.append("evaluations")
        old_members = session.execute(
            select(PopulationMember.robot_id, PopulationMember.rank).where(
                PopulationMember.run_id == run_id, PopulationMember.generation == gen
            )
        ).all()
        if sorted(tuple(m) for m in old_members) != sorted(pairs):
            differs.append("members")
        if differs:
            raise ValueError(
                f"generation: generation {gen} of run {run_id} is already written with "
                f"different {', '.join(differs)}"
            )
        return False

    if gen != last + 1:
        raise ValueError(
            f"generation: run {run_id} has completed generation {last}, so the next "
            f"one is {last + 1}, got {gen}"
        )
    statuses = _rows_by_id(session, run_id, [robot_id for robot_id, _ in pairs], (Robot.status,))
    missing = sorted(robot_id for robot_id, _ in pairs if robot_id not in statuses)
    if missing:
        raise ValueError(f"members: robots {missing[:10]} are not in run {run_id}")
    pending = sorted(robot_id for robot_id, row in statuses.items() if row[1] == "pending")
    if pending:
        raise ValueError(f"members: robots {pending[:10]} of run {run_id} have no result yet")

    now = utcnow()
    session.execute(
        insert(PopulationMember),
        [
            {"run_id": run_id, "generation": gen, "robot_id": robot_id, "rank": rank}
            for robot_id, rank in pairs
        ],
    )
    session.execute(
        insert(GenerationStat).values(
            run_id=run_id, generation=gen, evaluations=total, created_at=now, **values
        )
    )
    session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(generation=gen, evaluations=total, updated_at=now)
        .execution_options(synchronize_session=False)
    )
    return True


def set_diversity(
    session: Session, run_id: int, generation: int, value: float, *, paper: float
) -> None:
    """Store a generation's population diversity, both measures: ``value`` the zss tree
    edit distance and ``paper`` the paper's top-down one (computed after the generation,
    off the coordinator's critical path). Overwrites: each is a pure function of the
    population, so a recomputation gives the same numbers."""
    number = _float("value", value)
    paper_number = _float("paper", paper)
    stmt = (
        update(GenerationStat)
        .where(GenerationStat.run_id == run_id, GenerationStat.generation == generation)
        .values(diversity=number, diversity_paper=paper_number)
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) != 1:
        raise NotFoundError(f"generation: run {run_id} has no generation {generation}")


def generations_missing_diversity(session: Session, run_id: int) -> list[int]:
    """Written generations missing either diversity measure: a coordinator died before
    storing it, or the generation was recorded before ``diversity_paper`` existed."""
    missing = or_(GenerationStat.diversity.is_(None), GenerationStat.diversity_paper.is_(None))
    stmt = (
        select(GenerationStat.generation)
        .where(GenerationStat.run_id == run_id, missing)
        .order_by(GenerationStat.generation)
    )
    return list(session.execute(stmt).scalars())


def population(session: Session, run_id: int, generation: int) -> list[RobotRow]:
    """The robots of a generation's population after survivor selection, best rank first."""
    stmt = (
        select(*_ROBOT_COLUMNS)
        .join(
            PopulationMember,
            and_(
                PopulationMember.run_id == Robot.run_id,
                PopulationMember.robot_id == Robot.robot_id,
            ),
        )
        .where(PopulationMember.run_id == run_id, PopulationMember.generation == generation)
        .order_by(PopulationMember.rank)
    )
    return [_robot_row(row) for row in session.execute(stmt)]


def generation_stats(session: Session, run_id: int) -> list[GenerationStatsRow]:
    """Every written generation's statistics, in generation order."""
    stmt = (
        select(*_STATS_COLUMNS)
        .where(GenerationStat.run_id == run_id)
        .order_by(GenerationStat.generation)
    )
    return [_stats_row(row) for row in session.execute(stmt)]
