"""Retrying transient database errors, so a PostgreSQL restart or a busy SQLite file costs
a few retries instead of the run.

Retry whole transactions, not single statements: ``fn`` should open a session, do its
work, commit, and return. The query functions' writes are idempotent, so a transaction
that actually committed just before the connection dropped can safely run again (e.g.
``record_result`` then returns False)::

    def step() -> bool:
        with sessions() as session:
            done = db.record_result(session, run_id, robot_id, result)
            session.commit()
            return done

    db.with_retries(step)
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Final, TypeVar

from sqlalchemy.exc import DisconnectionError, InterfaceError, OperationalError

from robofarm.db.errors import TransientError

__all__ = [
    "DEFAULT_PATIENCE_SECONDS",
    "LEASE_SECONDS",
    "RETRIED_ERRORS",
    "is_transient",
    "patience_for",
    "reason",
    "with_retries",
]

T = TypeVar("T")
log = logging.getLogger(__name__)

RETRIED_ERRORS: Final = (OperationalError, DisconnectionError, InterfaceError)
"""Connection lost, server restarting, lock/busy timeouts, deadlocks, serialisation
failures: errors where the same transaction may well succeed a moment later."""

_PERMANENT_SQLITE: Final = ("no such table", "no such column", "syntax error", "has no column")
"""SQLite reports schema mistakes as OperationalError too; retrying those only delays the
traceback, so they are raised at once."""


def is_transient(error: BaseException) -> bool:
    """Whether ``with_retries`` retries ``error``."""
    if not isinstance(error, RETRIED_ERRORS):
        return False
    message = str(getattr(error, "orig", None) or error).lower()
    return not any(text in message for text in _PERMANENT_SQLITE)


LEASE_SECONDS: Final = 60.0
"""A coordinator's lease by default (``Coordinator(lease_ttl=...)``)."""


def patience_for(lease_seconds: float) -> float:
    """How long to retry for a coordinator whose lease lasts ``lease_seconds``: one and a
    half leases (at least 90 s), so a database outage up to the lease length costs its run
    nothing but time (the heartbeat's lease and every write just wait it out)."""
    return max(1.5 * LEASE_SECONDS, 1.5 * lease_seconds)


DEFAULT_PATIENCE_SECONDS: Final = patience_for(LEASE_SECONDS)
"""How long ``with_retries`` keeps retrying by default: 90 s, for the default lease."""


def reason(error: BaseException) -> str:
    """The driver's first line for ``error``: what went wrong, without SQLAlchemy's copy
    of the statement and its parameters (a whole INSERT of samples, for a lock)."""
    cause = getattr(error, "orig", None) or error
    text = str(cause).strip()
    return (text.splitlines() or [type(cause).__name__])[0][:300]


def with_retries(
    fn: Callable[[], T],
    *,
    attempts: int | None = None,
    delay: float = 0.5,
    backoff: float = 2.0,
    max_delay: float = 10.0,
    patience: float = DEFAULT_PATIENCE_SECONDS,
    sleep: Callable[[float], None] = time.sleep,
) -> T:
    """Call ``fn()`` until it succeeds, retrying transient database errors.

    Waits ``delay`` seconds after the first failure, multiplied by ``backoff`` after each
    further one (capped at ``max_delay``): 0.5, 1, 2, 4, 8, 10, 10, ... s. By default it
    retries until the waits add up to ``patience`` seconds (90: a PostgreSQL restart or
    an outage up to the lease length); ``attempts``, if given, bounds the calls instead.
    Each retry logs one line, the driver's reason (never the SQL). Other exceptions
    propagate at once. When it gives up it raises ``TransientError`` chained to the last
    error.
    """
    if attempts is not None and (
        isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1
    ):
        raise ValueError(f"attempts: must be an integer >= 1, got {attempts!r}")
    for name, value in (
        ("delay", delay),
        ("backoff", backoff),
        ("max_delay", max_delay),
        ("patience", patience),
    ):
        if not isinstance(value, int | float) or value < 0:
            raise ValueError(f"{name}: must be a number >= 0, got {value!r}")
    wait = float(delay)
    waited = 0.0
    attempt = 0
    while True:
        attempt += 1
        last = attempt == attempts if attempts is not None else waited + wait > patience
        try:
            return fn()
        except RETRIED_ERRORS as error:
            if not is_transient(error):
                raise
            if last:
                raise TransientError(
                    f"database still failing after {attempt} attempts "
                    f"({waited:.0f} s): {reason(error)}"
                ) from error
            of = f" of {attempts}" if attempts is not None else ""
            log.warning(
                "transient database error (attempt %d%s, retrying in %.2f s): %s",
                attempt,
                of,
                wait,
                reason(error),
            )
        sleep(wait)
        waited += wait
        wait = min(wait * backoff, max_delay)
