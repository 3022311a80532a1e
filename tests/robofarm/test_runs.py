"""``serve_runs``, the loop behind ``robofarm coordinator`` and ``robofarm serve``."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from robofarm import db
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.runs import serve_runs
from robofarm.worker.task import TaskRequest, TaskResult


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


def _queue(sessions: db.SessionFactory, seeds: Sequence[int]) -> list[int]:
    from robofarm.coordinator.config import build_config
    from tests.conftest import TINY

    ids = []
    for seed in seeds:
        config = build_config(
            preset="quick", overrides={**TINY, "seed": seed, "generations": 3, "duration": 2.0}
        )
        with sessions() as session:
            ids.append(db.create_run(session, config=config.model_dump(mode="json"), seed=seed))
            session.commit()
    return ids


@pytest.mark.ray
@pytest.mark.slow
def test_concurrent_runs_on_a_shared_farm_equal_runs_one_after_another(tmp_path: Path) -> None:
    from robofarm.coordinator.dispatch import RayDispatcher

    dumps = {}
    for mode in ("serial", "concurrent"):
        engine = db.make_engine(f"sqlite:///{tmp_path}/{mode}.sqlite")
        db.migrate(engine)
        sessions = db.session_factory(engine)
        ids = _queue(sessions, [1, 2, 3])
        if mode == "serial":
            done = serve_runs(sessions, local=True, ray_address=None, poll_seconds=0.1, once=True)
        else:
            farm = RayDispatcher(num_cpus=2)
            try:
                done = serve_runs(
                    sessions,
                    local=False,
                    ray_address=None,
                    poll_seconds=0.1,
                    once=True,
                    dispatcher=farm,
                    concurrent_runs=2,
                )
                assert farm.slots.used == 0  # every slot given back
            finally:
                farm.close()
        assert done == 3
        with sessions() as session:
            dumps[mode] = [db.dump_run(session, i) for i in ids]
            rows = [db.get_run(session, i) for i in ids]
        engine.dispose()
        if mode == "concurrent":
            first, second = rows[0], rows[1]
            assert first is not None and second is not None
            assert first.started_at is not None and second.started_at is not None
            assert first.finished_at is not None and second.finished_at is not None
            # Both were driven at once: each started before the other finished.
            assert second.started_at < first.finished_at
            assert first.started_at < second.finished_at
    assert dumps["serial"] == dumps["concurrent"]
