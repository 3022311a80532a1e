"""A small in-process limiter: at most N runs queued per client address per minute.

One server process holds the counts (a sliding window of launch times per address), which
is enough to keep one careless script from queueing hundreds of runs a second; a farm
behind several API processes gets N per process. Only launches are counted: reading is
cheap, and a run is what holds the farm.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable


class RateLimited(Exception):
    """Over the limit; ``retry_after`` seconds until the oldest launch leaves the window."""

    def __init__(self, retry_after: float, limit: int) -> None:
        super().__init__(
            f"at most {limit} runs per minute from one client; retry in {retry_after:.0f} s"
        )
        self.retry_after = retry_after
        self.limit = limit


class RateLimiter:
    WINDOW_SECONDS = 60.0

    def __init__(self, *, per_minute: int, clock: Callable[[], float] = time.monotonic) -> None:
        if isinstance(per_minute, bool) or not isinstance(per_minute, int) or per_minute < 1:
            raise ValueError(f"per_minute: must be a whole number >= 1, got {per_minute!r}")
        self.per_minute = per_minute
        self._clock = clock
        self._lock = threading.Lock()
        self._seen: dict[str, deque[float]] = {}

    def hit(self, client: str) -> None:
        """Count one launch by ``client``; raises ``RateLimited`` (and counts nothing) when
        it already launched ``per_minute`` runs in the last minute."""
        now = self._clock()
        with self._lock:
            times = self._seen.setdefault(client, deque())
            while times and times[0] <= now - self.WINDOW_SECONDS:
                times.popleft()
            if len(times) >= self.per_minute:
                wait = max(1.0, math.ceil(times[0] + self.WINDOW_SECONDS - now))
                raise RateLimited(wait, self.per_minute)
            times.append(now)
            if len(self._seen) > 10_000:  # forget idle clients, so memory stays bounded
                for key in [k for k, v in self._seen.items() if not v or v[-1] <= now - 60]:
                    del self._seen[key]
