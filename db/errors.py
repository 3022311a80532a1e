"""Exceptions the database layer raises on purpose, so callers can tell them apart."""

from __future__ import annotations

__all__ = ["NotFoundError", "TransientError"]


class NotFoundError(ValueError):
    """A run, robot or generation the caller named does not exist.

    A ``ValueError`` (the caller passed a bad id), kept distinct so the API can answer 404
    instead of 422.
    """


class TransientError(RuntimeError):
    """``with_retries`` gave up: the database stayed unreachable or locked for every
    attempt. The last underlying error is chained as ``__cause__``."""
