"""``serve_runs``, the loop behind ``robofarm coordinator`` and ``robofarm serve``."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator, Sequence

import db
from coordinator.dispatch import LocalDispatcher
from robofarm.runs import serve_runs
from worker.task import TaskRequest, TaskResult


class _Owned:
    """A caller's dispatcher: serve_runs uses it and leaves closing it to the caller."""

    def __init__(self) -> None:
        self._local = LocalDispatcher()
        self.closed = False

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        return self._local.run(requests, stop=stop)

    def close(self) -> None:
        self.closed = True


def test_stop_ends_the_wait_for_new_runs_at_once(sqlite_url: str) -> None:
    engine = db.make_engine(sqlite_url)
    db.migrate(engine)
    stop = threading.Event()
    dispatcher = _Owned()
    finished: list[int] = []
    thread = threading.Thread(
        target=lambda: finished.append(
            serve_runs(
                db.session_factory(engine),
                local=True,
                ray_address=None,
                poll_seconds=600,  # a stop must not wait for the next look
                once=False,
                log=lambda _: None,
                stop=stop,
                dispatcher=dispatcher,
            )
        )
    )
    thread.start()
    time.sleep(0.3)
    started = time.monotonic()
    stop.set()
    thread.join(10)
    assert not thread.is_alive() and finished == [0]
    assert time.monotonic() - started < 2
    assert not dispatcher.closed
    engine.dispose()
