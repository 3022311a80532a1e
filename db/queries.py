"""Every read and write robofarm makes: plain functions over a ``Session``.

Transaction convention
----------------------
Every function takes a ``Session`` and runs its statements in the session's current
transaction; **the caller commits** (or rolls back on an exception). Nothing here commits,
so the caller decides what is atomic, e.g.::

    with sessions() as session:          # sessions = db.session_factory(engine)
        won = db.claim_run(session, run_id, owner, ttl_seconds=60)
        session.commit()

The functions whose correctness depends on atomicity are written so that one statement
decides: ``claim_run`` and ``renew_lease`` are single conditional ``UPDATE``s (PostgreSQL
re-checks the condition after waiting for a competing writer's row lock; SQLite serialises
writers on the file lock), and ``record_result`` writes a robot's samples only if its own
conditional ``UPDATE ... WHERE status = 'pending'`` matched. Commit right after such a call:
until then the row (PostgreSQL) or the whole file (SQLite) stays locked for other writers.

Because writes are idempotent (``add_robots``, ``record_result``, ``write_generation``),
a transaction that failed in doubt (connection lost around the commit) can simply be run
again, which is what ``db.with_retries`` is for.

Functions return frozen snapshots (``db.rows``), never ORM objects. Bad arguments raise
``ValueError`` naming the argument; a missing run, robot or generation raises
``NotFoundError`` (a ``ValueError`` too).
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Iterator, Mapping, Sequence
from datetime import datetime, timedelta
from typing import Any, Final, TypeAlias, TypeVar, cast

from sqlalchemy import (
    ColumnElement,
    CursorResult,
    Result,
    Row,
    and_,
    delete,
    func,
    insert,
    literal,
    or_,
    select,
    update,
)
from sqlalchemy.orm import InstrumentedAttribute, Session

from robofarm.db.errors import NotFoundError
from robofarm.db.models import (
    ROBOT_STATUSES,
    RUN_STATUSES,
    TERMINAL_RUN_STATUSES,
    GenerationStat,
    PopulationMember,
    Robot,
    Run,
    Sample,
)
from robofarm.db.rows import (
    GenerationStats,
    GenerationStatsRow,
    NewRobot,
    RobotResult,
    RobotRow,
    RobotSummary,
    RunRow,
    SampleRow,
)
from robofarm.db.types import UTCDateTime, utcnow

__all__ = [
    "add_robots",
    "best_robots",
    "cancel_run",
    "claim_run",
    "claimable_runs",
    "create_run",
    "delete_run",
    "dump_run",
    "generation_stats",
    "generations_missing_diversity",
    "get_robot",
    "get_run",
    "list_robots",
    "list_runs",
    "pending_robots",
    "population",
    "record_result",
    "record_results",
    "release_lease",
    "renew_lease",
    "robot_lineage",
    "robot_samples",
    "robots_of_generation",
    "run_progress",
    "set_diversity",
    "set_run_status",
    "survived_generations",
    "write_generation",
]

_CHUNK: Final = 500
"""Ids per ``IN (...)`` list: far below SQLite's and PostgreSQL's parameter limits."""
_INT32: Final = 2**31
_INT64: Final = 2**63
_CLAIMABLE: Final = ("queued", "running")

_RUN_COLUMNS: Final = (
    Run.id,
    Run.name,
    Run.config,
    Run.seed,
    Run.status,
    Run.created_at,
    Run.started_at,
    Run.finished_at,
    Run.updated_at,
    Run.generation,
    Run.evaluations,
    Run.lease_owner,
    Run.lease_expires_at,
    Run.error,
)
_ROBOT_COLUMNS: Final = (
    Robot.run_id,
    Robot.robot_id,
    Robot.parent_id,
    Robot.generation,
    Robot.genome,
    Robot.status,
    Robot.fitness,
    Robot.learned_params,
    Robot.evaluations,
    Robot.unstable_samples,
    Robot.error,
    Robot.simulation_seconds,
    Robot.optimizer_seconds,
    Robot.wall_seconds,
    Robot.node,
    Robot.created_at,
    Robot.finished_at,
)
_SUMMARY_COLUMNS: Final = (
    Robot.robot_id,
    Robot.parent_id,
    Robot.generation,
    Robot.status,
    Robot.fitness,
    Robot.evaluations,
)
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

T = TypeVar("T")
AnyRow: TypeAlias = Row[*tuple[Any, ...]]


# --------------------------------------------------------------------------- validation


def _int(name: str, value: object, *, minimum: int | None = None, bits: int = 64) -> int:
    """An integer argument (numpy integers welcome, bools not), range-checked so that the
    database never silently truncates or rejects it with a driver error."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    number = int(value)
    limit = _INT32 if bits == 32 else _INT64
    if not -limit <= number < limit:
        raise ValueError(f"{name}: {number} does not fit a {bits}-bit integer column")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {number}")
    return number


def _float(name: str, value: object) -> float:
    """A finite float: SQLite stores NaN as NULL and JSON has no inf, so neither may enter."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name}: must be finite, got {number!r}")
    return number


def _floats(name: str, values: object) -> list[float]:
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise ValueError(f"{name}: expected a sequence of numbers, got {type(values).__name__}")
    out = []
    for i, value in enumerate(values):
        # Plain finite floats, nearly every value a run writes, skip the general check.
        if type(value) is float and math.isfinite(value):
            out.append(value)
        else:
            out.append(_float(f"{name}[{i}]", value))
    return out


def _text(name: str, value: object, *, max_length: int | None = None) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name}: expected a string, got {type(value).__name__}")
    if max_length is not None and len(value) > max_length:
        raise ValueError(f"{name}: at most {max_length} characters, got {len(value)}")
    return value


def _optional_text(name: str, value: object, *, max_length: int | None = None) -> str | None:
    return None if value is None else _text(name, value, max_length=max_length)


def _owner(owner: object) -> str:
    text = _text("owner", owner, max_length=200)
    if not text:
        raise ValueError("owner: must not be empty")
    return text


def _ttl(ttl_seconds: object) -> timedelta:
    seconds = _float("ttl_seconds", ttl_seconds)
    if seconds <= 0:
        raise ValueError(f"ttl_seconds: must be > 0, got {seconds}")
    return timedelta(seconds=seconds)


def _now(now: datetime | None) -> datetime:
    if now is None:
        return utcnow()
    if not isinstance(now, datetime) or now.tzinfo is None or now.utcoffset() is None:
        raise ValueError(f"now: expected an aware datetime, got {now!r}")
    return now


def _run_status(status: object, name: str = "status") -> str:
    if status not in RUN_STATUSES:
        raise ValueError(f"{name}: expected one of {', '.join(RUN_STATUSES)}, got {status!r}")
    return str(status)


def _json_object(name: str, value: object) -> dict[str, Any]:
    """A JSON object, normalised through a JSON round trip so that what ``get_run`` returns
    equals what was stored (tuples become lists, keys strings)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{name}: expected a JSON object (dict), got {type(value).__name__}")
    try:
        normalised = json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: not JSON-serialisable ({error})") from None
    return cast(dict[str, Any], normalised)


def _genome(name: str, value: object) -> str:
    text = _text(name, value)
    try:
        json.loads(text)
    except ValueError as error:
        raise ValueError(f"{name}: not valid JSON ({error})") from None
    return text


# --------------------------------------------------------------------------- helpers


def _rowcount(result: Result[Any]) -> int:
    """Rows matched by an UPDATE/DELETE (``Session.execute`` is typed as a plain Result)."""
    return cast(CursorResult[Any], result).rowcount


def _chunks(items: Sequence[T], size: int = _CHUNK) -> Iterator[Sequence[T]]:
    for start in range(0, len(items), size):
        yield items[start : start + size]


def _utc(now: datetime) -> ColumnElement[datetime]:
    """A timestamp literal typed as the columns are, so it is converted the same way."""
    return literal(now, type_=UTCDateTime())


def _run_row(row: AnyRow) -> RunRow:
    return RunRow(**row._mapping)


def _robot_row(row: AnyRow) -> RobotRow:
    values = dict(row._mapping)
    params = values["learned_params"]
    values["learned_params"] = None if params is None else tuple(float(p) for p in params)
    return RobotRow(**values)


def _summary_row(row: AnyRow) -> RobotSummary:
    return RobotSummary(**row._mapping)


def _stats_row(row: AnyRow) -> GenerationStatsRow:
    return GenerationStatsRow(**row._mapping)


def _require_run(session: Session, run_id: int, *, lock: bool = False) -> int:
    """The run's last completed generation, optionally row-locked (PostgreSQL; SQLite
    serialises writers anyway) so a read-then-write sequence is not interleaved."""
    stmt = select(Run.generation).where(Run.id == run_id)
    if lock:
        stmt = stmt.with_for_update()
    generation = session.execute(stmt).scalar_one_or_none()
    if generation is None:
        raise NotFoundError(f"run_id: no run {run_id}")
    return int(generation)


def _rows_by_id(
    session: Session,
    run_id: int,
    robot_ids: Sequence[int],
    columns: Sequence[InstrumentedAttribute[Any]],
) -> dict[int, tuple[Any, ...]]:
    """Rows ``(robot_id, *columns)`` of the given robots that exist, by robot_id."""
    found: dict[int, tuple[Any, ...]] = {}
    for chunk in _chunks(robot_ids):
        stmt = select(Robot.robot_id, *columns).where(
            Robot.run_id == run_id, Robot.robot_id.in_(chunk)
        )
        for row in session.execute(stmt):
            found[row[0]] = tuple(row)
    return found


# --------------------------------------------------------------------------- runs


def create_run(
    session: Session, *, config: Mapping[str, Any], seed: int, name: str | None = None
) -> int:
    """Insert a ``queued`` run and return its id (assigned by the database)."""
    values = {
        "config": _json_object("config", config),
        "seed": _int("seed", seed),
        "name": _optional_text("name", name, max_length=200),
        "status": "queued",
        "generation": -1,
        "evaluations": 0,
    }
    now = utcnow()
    stmt = insert(Run).values(**values, created_at=now, updated_at=now).returning(Run.id)
    return int(session.execute(stmt).scalar_one())


def get_run(session: Session, run_id: int) -> RunRow | None:
    row = session.execute(select(*_RUN_COLUMNS).where(Run.id == run_id)).one_or_none()
    return None if row is None else _run_row(row)


def list_runs(session: Session, *, status: str | None = None) -> list[RunRow]:
    """All runs (or those with ``status``), oldest first."""
    stmt = select(*_RUN_COLUMNS).order_by(Run.id)
    if status is not None:
        stmt = stmt.where(Run.status == _run_status(status))
    return [_run_row(row) for row in session.execute(stmt)]


def _lease_free(owner: str, now: datetime) -> ColumnElement[bool]:
    return or_(
        Run.lease_owner.is_(None),
        Run.lease_owner == owner,
        Run.lease_expires_at.is_(None),
        Run.lease_expires_at <= _utc(now),
    )


def claimable_runs(session: Session, *, now: datetime | None = None) -> list[RunRow]:
    """Runs a coordinator could claim now: queued or running with no live lease (a
    coordinator died), oldest first."""
    moment = _now(now)
    stmt = (
        select(*_RUN_COLUMNS)
        .where(
            Run.status.in_(_CLAIMABLE),
            or_(
                Run.lease_owner.is_(None),
                Run.lease_expires_at.is_(None),
                Run.lease_expires_at <= _utc(moment),
            ),
        )
        .order_by(Run.id)
    )
    return [_run_row(row) for row in session.execute(stmt)]


def claim_run(
    session: Session,
    run_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Take (or re-take) the lease on a run; True iff this caller now holds it.

    Succeeds iff the run exists, is queued or running, and its lease is free, expired, or
    already ``owner``'s; then the run is ``running`` (``started_at`` set the first time) and
    leased to ``owner`` until ``now + ttl_seconds``. One conditional UPDATE, so of two
    coordinators racing for a run exactly one wins, on SQLite and PostgreSQL alike.
    Commit promptly: the row stays locked until then.
    """
    who = _owner(owner)
    ttl = _ttl(ttl_seconds)
    moment = _now(now)
    stmt = (
        update(Run)
        .where(Run.id == run_id, Run.status.in_(_CLAIMABLE), _lease_free(who, moment))
        .values(
            status="running",
            started_at=func.coalesce(Run.started_at, _utc(moment)),
            lease_owner=who,
            lease_expires_at=moment + ttl,
            updated_at=moment,
        )
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def renew_lease(
    session: Session,
    run_id: int,
    owner: str,
    ttl_seconds: float,
    now: datetime | None = None,
) -> bool:
    """Extend ``owner``'s lease to ``now + ttl_seconds``; False if it is not ``owner``'s any
    more (taken over after expiring, released) or the run is no longer ``running`` (e.g.
    cancelled through the API): either way the coordinator must stop. An expired lease
    that nobody took over is renewed."""
    who = _owner(owner)
    ttl = _ttl(ttl_seconds)
    moment = _now(now)
    stmt = (
        update(Run)
        .where(Run.id == run_id, Run.status == "running", Run.lease_owner == who)
        .values(lease_expires_at=moment + ttl, updated_at=moment)
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def release_lease(session: Session, run_id: int, owner: str) -> bool:
    """Give up ``owner``'s lease (the status is left alone, so a still-running run can be
    claimed at once by another coordinator). False if ``owner`` did not hold it."""
    who = _owner(owner)
    stmt = (
        update(Run)
        .where(Run.id == run_id, Run.lease_owner == who)
        .values(lease_owner=None, lease_expires_at=None, updated_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    return _rowcount(session.execute(stmt)) == 1


def set_run_status(
    session: Session,
    run_id: int,
    status: str,
    *,
    error: str | None = None,
    now: datetime | None = None,
) -> None:
    """Set a run's status and error text (None clears it).

    A terminal status (finished, failed, cancelled) sets ``finished_at`` and drops the
    lease, so the run cannot be claimed again; a non-terminal one clears ``finished_at``
    (re-queueing a failed run). Setting ``cancelled`` on a running run makes its
    coordinator's next ``renew_lease`` return False.
    """
    value = _run_status(status)
    moment = _now(now)
    values: dict[str, Any] = {
        "status": value,
        "error": _optional_text("error", error),
        "updated_at": moment,
    }
    if value in TERMINAL_RUN_STATUSES:
        values.update(finished_at=moment, lease_owner=None, lease_expires_at=None)
    else:
        values["finished_at"] = None
    stmt = (
        update(Run)
        .where(Run.id == run_id)
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) != 1:
        raise NotFoundError(f"run_id: no run {run_id}")


def cancel_run(session: Session, run_id: int, *, now: datetime | None = None) -> str | None:
    """Cancel a run unless it has ended; returns None, or the terminal status it already had.

    One conditional UPDATE, so a coordinator finishing the run at the same moment is never
    overwritten, on SQLite as on PostgreSQL. Its coordinator's next ``renew_lease`` fails
    and it cancels its tasks. Raises NotFoundError for no run.
    """
    moment = _now(now)
    stmt = (
        update(Run)
        .where(Run.id == run_id, Run.status.not_in(TERMINAL_RUN_STATUSES))
        .values(
            status="cancelled",
            updated_at=moment,
            finished_at=moment,
            lease_owner=None,
            lease_expires_at=None,
        )
        .execution_options(synchronize_session=False)
    )
    if _rowcount(session.execute(stmt)) == 1:
        return None
    status = session.execute(select(Run.status).where(Run.id == run_id)).scalar_one_or_none()
    if status is None:
        raise NotFoundError(f"run_id: no run {run_id}")
    return str(status)


def delete_run(session: Session, run_id: int) -> bool:
    """Delete a run and (by ``ON DELETE CASCADE``) all its robots, samples, population and
    statistics. False if there was no such run."""
    stmt = delete(Run).where(Run.id == run_id).execution_options(synchronize_session=False)
    return _rowcount(session.execute(stmt)) == 1


# --------------------------------------------------------------------------- robots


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
        SampleRow(
            idx=idx, params=tuple(float(p) for p in params), fitness=fitness, zeroed_by=rule
        )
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


# --------------------------------------------------------------------------- generations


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


# --------------------------------------------------------------------------- reports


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
