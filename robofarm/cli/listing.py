"""``robofarm runs``: the runs of a database as a table or JSON, each in the state it is in.

A run's ``status`` column says ``running`` from its first claim until it ends, also while
nothing drives it (its coordinator was stopped by Ctrl-C, or died): what a person asks is
whether it is being driven now, so the listing shows the run's *state*: ``running`` only
while a coordinator's lease on it is live, ``stopped`` (resumable at once with ``robofarm
resume``) when the lease is released or lapsed. Reads the database only: neither the
dispatcher nor the learner is imported, so listing answers at once.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from robofarm.worker.stack import UNKNOWN

if TYPE_CHECKING:
    from sqlalchemy import Engine

    from robofarm.db import RunRow

STATES = ("queued", "running", "stopped", "finished", "failed", "cancelled")
"""Every state ``--status`` may ask for, in a run's order of life."""


def state_of(run: RunRow, now: datetime) -> str:
    """``running`` only under a live lease; a running row without one is ``stopped``."""
    if run.status != "running":
        return run.status
    live = run.lease_expires_at is not None and run.lease_expires_at > now
    return "running" if live else "stopped"


def elapsed_seconds(run: RunRow, now: datetime) -> float | None:
    """Wall time since the run first started: to its end, to now while it is driven, and
    to its last write while it is stopped (the time it spent, not the time it sat)."""
    if run.started_at is None:
        return None
    state = state_of(run, now)
    end = run.finished_at if run.finished_at is not None else now
    if state == "stopped":
        end = run.updated_at
    return max((end - run.started_at).total_seconds(), 0.0)


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    whole = int(seconds)
    return f"{whole // 3600}:{whole // 60 % 60:02d}:{whole % 60:02d}"


def _when(moment: datetime | None) -> str:
    return "-" if moment is None else moment.astimezone(UTC).strftime("%Y-%m-%d %H:%M")


def _time(moment: datetime | None) -> str | None:
    return None if moment is None else moment.isoformat()


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _rows(engine: Engine, state: str | None) -> tuple[list[RunRow], dict[int, float], datetime]:
    """The runs in ``state`` (every run for None), their best so far, and the moment their
    states were judged at, which the caller shows them at too: a lease that lapses between
    the two must not put a run filtered as running on the page as stopped. Read in one
    transaction over a Core connection (``db.listing``): no ORM session, no ORM import."""
    from robofarm.db.listing import best_so_far_of_runs, list_runs

    now = datetime.now(UTC)
    with engine.connect() as connection:
        rows = list_runs(connection)
        rows = [r for r in rows if state is None or state_of(r, now) == state]
        best = best_so_far_of_runs(connection, [r.id for r in rows])
    return rows, best, now


def runs_table(engine: Engine, *, db_option: str = "", state: str | None = None) -> str:
    """The runs as a table, oldest first. ``gen`` is the last completed generation (``-``
    before generation 0 is stored); ``best`` the best fitness so far in metres; ``physics``
    the fingerprint of the stack the run is simulated with; a run that makes no progress
    now has the reason on the line under it. ``db_option`` (`` --db URL``) goes into the
    hint of an empty database, so that the run it suggests lands in this one."""
    rows, best, now = _rows(engine, state)
    if not rows:
        if state is not None:
            return f"no {state} runs"
        return f"no runs yet: start one with `robofarm run --preset quick{db_option}`"
    cells = [
        {
            "id": str(r.id),
            "state": state_of(r, now),
            "gen": "-" if r.generation < 0 else str(r.generation),
            "evaluations": str(r.evaluations),
            "best": "-" if r.id not in best else f"{best[r.id]:.4f}",
            "seed": str(r.seed),
            "study": "-" if r.study_id is None else str(r.study_id),
            "condition": r.condition or "-",
            "physics": r.fingerprint or UNKNOWN,
            "started": _when(r.started_at),
            "elapsed": _clock(elapsed_seconds(r, now)),
            "name": r.name or "",
        }
        for r in rows
    ]
    right = {"id", "gen", "evaluations", "best", "seed", "study", "elapsed"}
    width = {key: max(len(key), *(len(c[key]) for c in cells)) for key in cells[0]}

    def line(values: dict[str, str]) -> str:
        parts = [
            values[k].rjust(width[k]) if k in right else values[k].ljust(width[k]) for k in width
        ]
        return "  ".join(parts).rstrip()

    lines = [line({key: key for key in width})]
    for r, c in zip(rows, cells, strict=True):
        lines.append(line(c))
        if r.waiting:
            lines.append(f"{'':>{width['id']}}  waiting: {_one_line(r.waiting)}")
    return "\n".join(lines)


def runs_json(engine: Engine, *, state: str | None = None) -> list[dict[str, Any]]:
    """The runs as ``robofarm runs --json`` prints them, oldest first: identity, ``status``
    as stored and ``state`` as it is (see the module), progress, the best fitness so far
    (null before a completed generation), times (ISO 8601, UTC) and ``elapsed_s``, and the
    software that simulates each: ``stack`` as recorded (null for runs recorded before
    stacks were), its ``fingerprint`` (``unknown`` then) and ``waiting``, why the run makes
    no progress now (null when nothing holds it up)."""
    rows, best, now = _rows(engine, state)
    return [
        {
            "id": r.id,
            "name": r.name,
            "status": r.status,
            "state": state_of(r, now),
            "seed": r.seed,
            "study_id": r.study_id,
            "condition": r.condition,
            "generation": r.generation,
            "evaluations": r.evaluations,
            "best_so_far": best.get(r.id),
            "created_at": _time(r.created_at),
            "started_at": _time(r.started_at),
            "finished_at": _time(r.finished_at),
            "elapsed_s": elapsed_seconds(r, now),
            "error": r.error,
            "stack": r.stack,
            "fingerprint": r.fingerprint or UNKNOWN,
            "waiting": r.waiting,
        }
        for r in rows
    ]
