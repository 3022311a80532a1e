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

__all__ = ["RETRIED_ERRORS", "is_transient", "with_retries"]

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


def with_retries(
    fn: Callable[[], T],
    *,
    attempts: int = 6,
    delay: float = 0.5,
    backoff: float = 2.0,
    max_delay: float = 10.0,
    sleep: Callable[[float], None] = time.sleep,
) -> T:
    """Call ``fn()`` until it succeeds, retrying transient database errors.

    Waits ``delay`` seconds after the first failure, multiplied by ``backoff`` after each
    further one (capped at ``max_delay``): the defaults wait 0.5, 1, 2, 4, 8 s, about 15 s
    in all, which covers a PostgreSQL restart. Other exceptions propagate at once. After
    ``attempts`` failures raises ``TransientError`` chained to the last error.
    """
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ValueError(f"attempts: must be an integer >= 1, got {attempts!r}")
    for name, value in (("delay", delay), ("backoff", backoff), ("max_delay", max_delay)):
        if not isinstance(value, int | float) or value < 0:
            raise ValueError(f"{name}: must be a number >= 0, got {value!r}")
    wait = float(delay)
    for attempt in range(1, attempts):
        try:
            return fn()
        except RETRIED_ERRORS as error:
            if not is_transient(error):
                raise
            log.warning(
                "transient database error (attempt %d of %d, retrying in %.2f s): %s",
                attempt,
                attempts,
                wait,
                error,
            )
        sleep(wait)
        wait = min(wait * backoff, max_delay)
    try:
        return fn()
    except RETRIED_ERRORS as error:
        if not is_transient(error):
            raise
        raise TransientError(
            f"database still failing after {attempts} attempts: {error}"
        ) from error
