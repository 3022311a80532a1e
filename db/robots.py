"""Robots and their results: add a generation's pending robots, record results with
their samples exactly once, and the robot reads a coordinator resumes from. The caller
owns the transaction (see ``robofarm.db``); both writes are idempotent, so a transaction
that failed in doubt can simply be run again.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import insert, select, update
from sqlalchemy.orm import Session

from robofarm.db._checks import _float, _floats, _genome, _int, _optional_text
from robofarm.db._sql import _ROBOT_COLUMNS, _require_run, _robot_row, _rowcount, _rows_by_id
from robofarm.db.errors import NotFoundError
from robofarm.db.models import Robot, Sample
from robofarm.db.rows import NewRobot, RobotResult, RobotRow
from robofarm.db.types import utcnow

__all__ = [
    "add_robots",
    "get_robot",
    "pending_robots",
    "record_result",
    "record_results",
    "robots_of_generation",
]


def add_robots(session: Session, run_id: int, robots: Sequence[NewRobot]) -> int:
    """Insert ``robots`` as ``pending``; returns how many were new.

    Idempotent, because a resumed coordinator re-creates the generation it was in: a robot
    that already exists with the same parent, generation and genome is skipped; one that
    exists with different data raises ValueError (two histories for one run). One
    executemany INSERT for the new ones.
    """
    if isinstance(robots, NewRobot) or not isinstance(robots, Sequence):
        raise ValueError(f"robots: expected a sequence of NewRobot, got {type(robots).__name__}")
    rows: list[dict[str, Any]] = []
    seen: set[int] = set()
    for i, new in enumerate(robots):
        if not isinstance(new, NewRobot):
            raise ValueError(f"robots[{i}]: expected NewRobot, got {type(new).__name__}")
        robot_id = _int(f"robots[{i}].robot_id", new.robot_id, minimum=0, bits=32)
        if robot_id in seen:
            raise ValueError(f"robots[{i}].robot_id: robot {robot_id} appears twice")
        seen.add(robot_id)
        parent_id = new.parent_id
        rows.append(
            {
                "run_id": run_id,
                "robot_id": robot_id,
                "parent_id": None
                if parent_id is None
                else _int(f"robots[{i}].parent_id", parent_id, minimum=0, bits=32),
                "generation": _int(f"robots[{i}].generation", new.generation, minimum=0, bits=32),
                "genome": _genome(f"robots[{i}].genome", new.genome),
            }
        )
    if not rows:
        return 0
    _require_run(session, run_id)
    existing = _rows_by_id(
        session,
        run_id,
        [r["robot_id"] for r in rows],
        (Robot.parent_id, Robot.generation, Robot.genome),
    )
    fresh: list[dict[str, Any]] = []
    for row in rows:
        old = existing.get(row["robot_id"])
        if old is None:
            fresh.append(row)
            continue
        for field, stored in zip(("parent_id", "generation", "genome"), old[1:], strict=True):
            if stored != row[field]:
                raise ValueError(
                    f"robots: robot {row['robot_id']} of run {run_id} already exists with a "
                    f"different {field}"
                )
    if fresh:
        now = utcnow()
        for row in fresh:
            row.update(status="pending", unstable_samples=0, created_at=now)
        session.execute(insert(Robot), fresh)
    return len(fresh)


def _result_values(result: RobotResult, now: datetime) -> dict[str, Any]:
    if not isinstance(result, RobotResult):
        raise ValueError(f"result: expected RobotResult, got {type(result).__name__}")
    if not isinstance(result.failed, bool):
        raise ValueError(f"result.failed: expected a bool, got {result.failed!r}")
    return {
        "status": "failed" if result.failed else "done",
        "fitness": _float("result.fitness", result.fitness),
        "learned_params": _floats("result.learned_params", result.learned_params),
        "evaluations": _int("result.evaluations", result.evaluations, minimum=0, bits=32),
        "unstable_samples": _int(
            "result.unstable_samples", result.unstable_samples, minimum=0, bits=32
        ),
        "error": _optional_text("result.error", result.error),
        "simulation_seconds": _float("result.simulation_seconds", result.simulation_seconds),
        "optimizer_seconds": _float("result.optimizer_seconds", result.optimizer_seconds),
        "wall_seconds": _float("result.wall_seconds", result.wall_seconds),
        "node": _optional_text("result.node", result.node, max_length=255),
        "fingerprint": _optional_text("result.fingerprint", result.fingerprint, max_length=32),
        "finished_at": now,
    }


ZEROED_BY = ("outliers", "fall", "unstable")


def _sample_rows(run_id: int, robot_id: int, result: RobotResult) -> list[dict[str, Any]]:
    samples = result.samples
    if isinstance(samples, str | bytes) or not isinstance(samples, Sequence):
        raise ValueError(f"result.samples: expected a sequence, got {type(samples).__name__}")
    zeroed = tuple(result.sample_zeroed_by)
    if zeroed and len(zeroed) != len(samples):
        raise ValueError(
            f"result.sample_zeroed_by: expected one entry per sample ({len(samples)}), "
            f"got {len(zeroed)}"
        )
    for idx, rule in enumerate(zeroed):
        if rule is not None and rule not in ZEROED_BY:
            raise ValueError(
                f"result.sample_zeroed_by[{idx}]: must be None or one of {', '.join(ZEROED_BY)}"
            )
    rows = []
    for idx, sample in enumerate(samples):
        if not isinstance(sample, Sequence) or len(sample) != 2:
            raise ValueError(f"result.samples[{idx}]: expected a (params, fitness) pair")
        params, fitness = sample
        rows.append(
            {
                "run_id": run_id,
                "robot_id": robot_id,
                "idx": idx,
                "params": _floats(f"result.samples[{idx}].params", params),
                "fitness": _float(f"result.samples[{idx}].fitness", fitness),
                "zeroed_by": zeroed[idx] if zeroed else None,
            }
        )
    return rows


def record_result(session: Session, run_id: int, robot_id: int, result: RobotResult) -> bool:
    """Store a robot's result and all its samples, exactly once.

    The robot row is updated only ``WHERE status = 'pending'``; if that matched nothing (the
    result is already there, e.g. a retried transaction or a duplicate delivery) nothing is
    written and False is returned. Raises NotFoundError if the robot does not exist.
    ``result.failed`` stores status ``failed`` (with ``result.error``) instead of ``done``;
    fitness and the rest are stored as given either way.
    """
    return record_results(session, run_id, [(robot_id, result)])[0]


def _claim_result(session: Session, run_id: int, robot_id: int, values: dict[str, Any]) -> bool:
    """The robot's row takes the result if it is still pending; False if it was not."""
    stmt = (
        update(Robot)
        .where(Robot.run_id == run_id, Robot.robot_id == robot_id, Robot.status == "pending")
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) == 1:
        return True
    exists = session.execute(
        select(Robot.status).where(Robot.run_id == run_id, Robot.robot_id == robot_id)
    ).first()
    if exists is None:
        raise NotFoundError(f"robot_id: no robot {robot_id} in run {run_id}")
    return False


def record_results(
    session: Session, run_id: int, results: Sequence[tuple[int, RobotResult]]
) -> list[bool]:
    """``record_result`` for several (robot_id, result) pairs in the caller's one
    transaction: when results arrive in bursts, one commit for all of them saves a disk
    flush per robot (the dominant cost on PostgreSQL), and the samples of every robot that
    took its result go in as one multi-row insert instead of one statement per robot."""
    # Every value is checked before any row is claimed, so bad input leaves nothing written.
    now = utcnow()
    checked = [
        (robot_id, _result_values(result, now), _sample_rows(run_id, robot_id, result))
        for robot_id, result in results
    ]
    taken = [_claim_result(session, run_id, robot_id, values) for robot_id, values, _ in checked]
    rows_of = [rows for _, _, rows in checked]
    samples = [row for rows, fresh in zip(rows_of, taken, strict=True) if fresh for row in rows]
    if samples:
        session.execute(insert(Sample), samples)
    return taken


def get_robot(session: Session, run_id: int, robot_id: int) -> RobotRow | None:
    stmt = select(*_ROBOT_COLUMNS).where(Robot.run_id == run_id, Robot.robot_id == robot_id)
    row = session.execute(stmt).one_or_none()
    return None if row is None else _robot_row(row)


def robots_of_generation(session: Session, run_id: int, generation: int) -> list[RobotRow]:
    """The robots born in ``generation`` (0: the initial population), by robot_id."""
    stmt = (
        select(*_ROBOT_COLUMNS)
        .where(Robot.run_id == run_id, Robot.generation == generation)
        .order_by(Robot.robot_id)
    )
    return [_robot_row(row) for row in session.execute(stmt)]


def pending_robots(session: Session, run_id: int) -> list[RobotRow]:
    """Robots still waiting for a result, by robot_id (what a resumed run re-dispatches)."""
    stmt = (
        select(*_ROBOT_COLUMNS)
        .where(Robot.run_id == run_id, Robot.status == "pending")
        .order_by(Robot.robot_id)
    )
    return [_robot_row(row) for row in session.execute(stmt)]
