"""``serve_runs``, the loop behind ``robofarm coordinator`` and ``robofarm serve``, and the
progress shown while runs are driven."""

from __future__ import annotations

import io
import re
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from robofarm import db
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.driving import ProgressBar, serve_runs
from robofarm.coordinator.runner import Progress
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
    """``auto`` on 2 CPUs with 4 robots a generation: 3 runs at once (12 tasks, 6 a CPU)."""
    from robofarm.coordinator.dispatch import RayDispatcher

    dumps = {}
    logged: list[str] = []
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
                    concurrent_runs=None,
                    log=logged.append,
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
            third = rows[2]  # ... and the third with them
            assert third is not None and third.started_at is not None
            assert third.started_at < min(first.finished_at, second.finished_at)
            assert any(line.startswith("concurrent runs: auto") for line in logged)
    assert dumps["serial"] == dumps["concurrent"]


def test_serving_some_runs_leaves_the_others_queued(tmp_path: Path) -> None:
    engine = db.make_engine(f"sqlite:///{tmp_path}/some.sqlite")
    db.migrate(engine)
    sessions = db.session_factory(engine)
    ids = _queue(sessions, [1, 2, 3])
    done = serve_runs(
        sessions,
        local=True,
        ray_address=None,
        poll_seconds=0.1,
        once=True,
        concurrent_runs=None,
        run_ids={ids[0], ids[2]},
        log=lambda _: None,
    )
    assert done == 2
    with sessions() as session:
        statuses = [run.status for run in (db.get_run(session, i) for i in ids) if run]
    engine.dispose()
    assert statuses == ["finished", "queued", "finished"]


def _progress(evaluations: int, *, total: int, best: float | None = 1.234) -> Progress:
    return Progress(
        run_id=3,
        generation=12,
        last_generation=166,
        robots_done=1,
        robots_total=200,
        evaluations=evaluations,
        max_evaluations=total,
        best_so_far=best,
        diversity=None,
        diversity_paper=None,
    )


def _frames(text: str) -> list[str]:
    """Each state tqdm drew, in order (it redraws a line after a carriage return)."""
    return [f.strip() for f in text.replace("\n", "\r").split("\r") if f.strip()]


def _rate(frame: str) -> float:
    """The evaluations per second a frame shows (``12.3eval/s``, ``1.66Meval/s``)."""
    found = re.search(r"([\d.]+)([kMG]?)eval/s", frame)
    assert found is not None, frame
    return float(found[1]) * {"": 1, "k": 1e3, "M": 1e6, "G": 1e9}[found[2]]


def test_the_bar_counts_whole_evaluations_and_rates_only_those_of_this_process() -> None:
    out = io.StringIO()
    bar = ProgressBar(enabled=True, file=out)
    bar(_progress(500_000, total=1_002_000))  # resumed half-way
    time.sleep(0.25)
    bar(_progress(500_010, total=1_002_000))
    bar.close()
    frames = _frames(out.getvalue())
    assert "500,000/1,002,000" in frames[0] and "500,010/1,002,000" in frames[-1]
    assert "best 1.234" in frames[-1]
    assert _rate(frames[-1]) < 100  # 10 evaluations in 0.25 s, not 500,010
    small = io.StringIO()
    bar = ProgressBar(enabled=True, file=small)
    bar(_progress(0, total=300, best=None))
    bar(_progress(5, total=300))
    bar.close()
    assert "| 5/300 [" in _frames(small.getvalue())[-1]


def test_after_a_resume_the_bar_starts_where_the_run_stood_with_its_best(
    sqlite_url: str,
) -> None:
    """A coordinator dies after 6 results (generation 0 and two of generation 1); the bar of
    the one resuming starts at their 12 evaluations with the best of all 6 robots."""
    from robofarm.coordinator.config import build_config
    from robofarm.coordinator.runner import Coordinator
    from tests.conftest import TINY, Crash, CrashingDispatcher

    engine = db.make_engine(sqlite_url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(preset="quick", overrides={**TINY, "seed": 4})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=4)
        session.commit()
    with pytest.raises(Crash):
        Coordinator(sessions=sessions, dispatcher=CrashingDispatcher(6)).run(run_id)
    with sessions() as session:
        recorded = [r for g in (0, 1) for r in db.robots_of_generation(session, run_id, g)]
    fitness = [r.fitness for r in recorded if r.status == "done" and r.fitness is not None]
    assert len(fitness) == 6
    out = io.StringIO()
    bar = ProgressBar(enabled=True, file=out)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), progress=bar).run(run_id)
    bar.close()
    engine.dispose()
    frames = _frames(out.getvalue())
    assert "| 12/24 [" in frames[0] and "robots 2/4" in frames[0]
    assert f"best {max(fitness):.3f}" in frames[0]
    assert "| 24/24 [" in frames[-1]
    assert "?eval/s" in frames[0]  # nothing evaluated by this process yet
    assert not any(re.search(r"\d\.\d+/", f) for f in frames)  # no 12.0/24.0


def test_a_coordinator_off_a_terminal_logs_a_line_per_generation_of_each_run(
    tmp_path: Path,
) -> None:
    from tests.conftest import TINY, run_cli

    url = f"sqlite:///{tmp_path / 'a.sqlite'}"
    sets = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]
    for seed in (1, 2):
        queued = run_cli("run", "--queue-only", "--seed", str(seed), "--db", url, *sets)
        assert queued.returncode == 0, queued.stderr
    out = run_cli("coordinator", "--local", "--once", "--db", url)
    assert out.returncode == 0, out.stderr
    for run_id in (1, 2):
        for generation in range(3):
            line = (
                rf"^robofarm coordinator: run {run_id}: generation {generation} of 0-2, "
                rf"{4 + 4 * generation}/12 robots, best -?\d+\.\d{{3}} "
                r"\(elapsed \d+:\d\d:\d\d\)$"
            )
            assert len(re.findall(line, out.stderr, flags=re.MULTILINE)) == 1, out.stderr
    assert "\r" not in out.stderr and "eval/s" not in out.stderr  # no bar in a log


def test_bars_of_runs_driven_at_once_each_take_a_line_of_their_own() -> None:
    from robofarm.coordinator.driving import _RunProgress

    shown = _RunProgress("bars", lambda _: None)
    with shown.of_run() as first, shown.of_run() as second:
        assert isinstance(first, ProgressBar) and isinstance(second, ProgressBar)
        assert (first.position, second.position) == (0, 1)
        with shown.of_run() as third:
            assert isinstance(third, ProgressBar) and third.position == 2
    with shown.of_run() as again:
        assert isinstance(again, ProgressBar) and again.position == 0
