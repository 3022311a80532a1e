"""Racing worker processes against each other, for the multi-process tests."""

from __future__ import annotations

import time
from collections.abc import Callable
from multiprocessing.pool import Pool
from typing import TypeVar

T = TypeVar("T")

CONTENDERS = 4
"""Processes in the ``spawn_pool`` fixture: how many race each other."""


def race(pool: Pool, fn: Callable[..., T], *args: object) -> list[T]:
    """Run ``fn(*args, start_at)`` once in every pool process, all released at one instant.
    ``fn`` must be a module-level function (it is pickled by name)."""
    start_at = time.time() + 0.1
    return pool.starmap(fn, [(*args, start_at)] * CONTENDERS, chunksize=1)


def wait_until(start_at: float) -> None:
    time.sleep(max(0.0, start_at - time.time()))
