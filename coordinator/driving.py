"""Driving runs: one run to its end (``robofarm run``, ``resume``), or every claimable run
and job of a database (``robofarm coordinator``, ``serve``), with their progress shown as a
bar per run on a terminal or a line per generation in a log. Making a run, config and row,
is ``coordinator.launch``."""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Collection, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from typing import Any, Literal, TextIO

from tqdm import tqdm

from robofarm import db
from robofarm.coordinator.child import ChildProcessDispatcher
from robofarm.coordinator.concurrency import AUTO_MAX_RUNS, AUTO_TASKS_PER_CPU, RunsAtOnce
from robofarm.coordinator.dispatch import Dispatcher, LocalDispatcher, RayDispatcher
from robofarm.coordinator.errors import CoordinatorStopped, LeaseError
from robofarm.coordinator.runner import Coordinator, Progress, ProgressCallback
from robofarm.coordinator.stopping import Stopped, received, stop_on_signals, stopped
from robofarm.coordinator.work import Work, claimable_work, drive_job, evaluable_here
from robofarm.worker.stack import current_fingerprint


class ProgressBar:
    """A tqdm bar over function evaluations, with generation, best and diversity beside it.

    The bar starts where the run stands at its first report (tqdm's ``initial``): after a
    resume the evaluations recorded before the stop are done already, not done now, so
    the rate and the time left count only what this process evaluates. Counts are whole
    numbers (tqdm's unit scaling, kept for the rate, would print 5 as ``5.00``).
    ``position`` is the bar's line when several runs are shown at once.
    """

    BAR_FORMAT = "{l_bar}{bar}| {n:,}/{total:,} [{elapsed}<{remaining}, {rate_fmt}{postfix}]"

    def __init__(
        self, *, enabled: bool, position: int | None = None, file: TextIO | None = None
    ) -> None:
        self._bar: tqdm[Any] | None = None
        self._enabled = enabled
        self._position = position
        self._file = file

    def __call__(self, progress: Progress) -> None:
        if not self._enabled:
            return
        best = "-" if progress.best_so_far is None else f"{progress.best_so_far:.3f}"
        ted = "-" if progress.diversity is None else f"{progress.diversity:.2f}"
        paper = "-" if progress.diversity_paper is None else f"{progress.diversity_paper:.2f}"
        postfix = (
            f"gen {progress.generation} of 0-{progress.last_generation} "
            f"robots {progress.robots_done}/{progress.robots_total} best {best} "
            f"TED {ted} paper TED {paper}"
        )
        if self._bar is None:
            self._bar = tqdm(
                total=progress.max_evaluations,
                initial=progress.evaluations,
                unit="eval",
                unit_scale=True,
                bar_format=self.BAR_FORMAT,
                desc=f"run {progress.run_id}",
                postfix=postfix,
                file=self._file if self._file is not None else sys.stderr,
                dynamic_ncols=True,
                position=self._position,
                leave=self._position in (None, 0),
            )
        self._bar.set_postfix_str(postfix, refresh=False)
        done = progress.evaluations - self._bar.n
        if done > 0:
            self._bar.update(done)  # tqdm's rate and time left see only these
        self._bar.refresh()

    @property
    def position(self) -> int | None:
        return self._position

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


class GenerationLog:
    """A line per generation of a run, for where a bar cannot redraw (a log file, CI):
    the generation of how many, the run's robots evaluated of all it will have, the best
    so far, and the time since this process took the run on. Generations recorded before
    a resume were logged by the process that recorded them."""

    def __init__(self, log: Callable[[str], None]) -> None:
        self._log = log
        self._started = time.monotonic()

    def __call__(self, progress: Progress) -> None:
        if not progress.generation_done:
            return
        best = "-" if progress.best_so_far is None else f"{progress.best_so_far:.3f}"
        elapsed = round(time.monotonic() - self._started)
        hours, rest = divmod(elapsed, 3600)
        self._log(
            f"run {progress.run_id}: generation {progress.generation} of "
            f"0-{progress.last_generation}, {progress.run_robots_done:,}/"
            f"{progress.run_robots_total:,} robots, best {best} "
            f"(elapsed {hours}:{rest // 60:02d}:{rest % 60:02d})"
        )

    def close(self) -> None:
        return None


ShownProgress = Literal["bars", "lines"]
"""How a run being driven is shown: a bar (a terminal) or a log line a generation."""


def shown_progress(*, quiet: bool = False, stream: TextIO | None = None) -> ShownProgress:
    """How a command shows the runs it drives: a bar where ``stream`` (standard error) is a
    terminal and nothing asks for quiet (``--json``), else a line a generation, since a bar
    off a terminal is a carriage-return redraw that a log or CI keeps as one long line."""
    stream = sys.stderr if stream is None else stream
    return "bars" if stream.isatty() and not quiet else "lines"


class _RunProgress:
    """The progress of each run a coordinator drives, shown as ``kind`` says (or not at all).

    Bars of runs driven at once each take a line of their own, the lowest free one, and
    give it back when their run ends, so a coordinator that drives one run after another
    keeps reusing the first."""

    def __init__(self, kind: ShownProgress | None, log: Callable[[str], None]) -> None:
        self._kind = kind
        self._log = log
        self._lines: set[int] = set()
        self._lock = threading.Lock()

    @contextmanager
    def of_run(self) -> Iterator[ProgressCallback | None]:
        if self._kind is None:
            yield None
            return
        if self._kind == "lines":
            yield GenerationLog(self._log)
            return
        with self._lock:
            line = min(set(range(len(self._lines) + 1)) - self._lines)
            self._lines.add(line)
        bar = ProgressBar(enabled=True, position=line)
        try:
            yield bar
        finally:
            bar.close()
            with self._lock:
                self._lines.discard(line)


def make_dispatcher(*, local: bool, ray_address: str | None) -> Dispatcher:
    """In-process evaluation, or Ray. While ``ray.init`` starts Ray, SIGTERM meets the
    handler it installs for that time, ``sys.exit(SIGTERM)``; that is a stop like any other
    (``Stopped``), not a silent exit with code 15."""
    if local:
        return LocalDispatcher()
    try:
        return RayDispatcher(address=ray_address)
    except SystemExit as error:
        if error.code != signal.SIGTERM:
            raise
        raise Stopped(signal.SIGTERM) from None


def drive(
    sessions: db.SessionFactory,
    run_id: int,
    *,
    local: bool,
    ray_address: str | None,
    progress: ShownProgress | None,
    lease_ttl: float = 60.0,
    log: Callable[[str], None] = print,
) -> dict[str, object]:
    """Drive ``run_id`` to its end in this process; the finished run's summary. Its
    progress is a bar, a ``log`` line a generation, or (None) not shown.

    SIGINT and SIGTERM stop it cleanly (``robofarm.coordinator.stopping``): ``Stopped`` naming the
    run
    is raised once its lease is released and the farm is shut down.
    """
    with stop_on_signals():
        bar: ProgressBar | GenerationLog = (
            GenerationLog(log) if progress == "lines" else ProgressBar(enabled=progress == "bars")
        )
        try:
            dispatcher = make_dispatcher(local=local, ray_address=ray_address)
            try:
                coordinator = Coordinator(
                    sessions=sessions, dispatcher=dispatcher, progress=bar, lease_ttl=lease_ttl
                )
                state = coordinator.run(run_id)
            finally:
                bar.close()
                dispatcher.close()
        except KeyboardInterrupt as interrupt:
            raise stopped((run_id,), interrupt) from None
    summary = state.summary()
    return {
        "run": run_id,
        "generation": state.generation,
        "evaluations": state.evaluations,
        "best_so_far": summary.best_so_far,
        "best": summary.best,
        "mean": summary.mean,
    }


def serve_runs(
    sessions: db.SessionFactory,
    *,
    local: bool,
    ray_address: str | None,
    poll_seconds: float,
    once: bool,
    lease_ttl: float = 60.0,
    log: Callable[[str], None] = print,
    stop: threading.Event | None = None,
    dispatcher: Dispatcher | None = None,
    concurrent_runs: int | None = 1,
    progress: ShownProgress | None = None,
    run_ids: Collection[int] | None = None,
) -> int:
    """Drive every claimable run (queued, or abandoned by a dead coordinator), oldest
    first, then every claimable job (``coordinator.work``; none when ``run_ids`` limits it to
    runs).

    Several of these may serve one database: the lease decides who drives which run. With
    ``once`` it returns when nothing is left to claim; otherwise it polls for new runs
    until ``stop`` is set (a server shutting down): then the run being driven stops at once,
    keeping its results, and its lease is released so any coordinator can resume it.
    ``dispatcher`` is one the caller made (and closes), e.g. in the main thread, since
    ``ray.init`` belongs there; by default one is made from ``local``/``ray_address``.
    With ``concurrent_runs`` > 1 it drives that many runs at once on one farm, their
    tasks sharing the farm's CPUs (``CpuSlots``): the CPUs one run leaves idle at its
    generational barrier go to the others; None sizes that from the farm
    (``coordinator.concurrency``; one at a time in this process without Ray). ``run_ids``
    limits it to those runs (a study's). ``progress`` shows each run driven: a bar each (``bars``,
    for a terminal) or a ``log`` line a generation (``lines``). Returns how many runs it
    drove to their end.

    In the main thread SIGINT and SIGTERM stop it cleanly (``robofarm.coordinator.stopping``): each
    run being driven keeps its results and releases its lease, the farm is closed, and
    ``Stopped`` names those runs.
    """
    if concurrent_runs is not None and concurrent_runs < 1:
        raise ValueError(f"concurrent_runs: must be >= 1 or None (auto), got {concurrent_runs}")
    shown = _RunProgress(progress, log)

    skipped: set[tuple[str, int]] = set()

    def claimable() -> list[Work]:
        work = claimable_work(sessions, run_ids)
        if isinstance(farm, RayDispatcher):
            return work  # the farm's nodes of each one's physics evaluate it
        return evaluable_here(work, current_fingerprint(), skipped, log)

    driving: list[int] = []
    with stop_on_signals():
        own = dispatcher is None
        farm: Dispatcher | None = dispatcher
        halt = stop if stop is not None else threading.Event()
        finished = 0
        try:
            if farm is None:
                farm = make_dispatcher(local=local, ray_address=ray_address)
            if concurrent_runs is None and not isinstance(farm, RayDispatcher):
                concurrent_runs = 1  # in this process, one robot at a time anyway
            if concurrent_runs != 1:
                return _serve_concurrently(
                    sessions,
                    farm,
                    runs=RunsAtOnce(fixed=concurrent_runs),
                    claimable=claimable,
                    poll_seconds=poll_seconds,
                    once=once,
                    lease_ttl=lease_ttl,
                    log=log,
                    halt=halt,
                    shown=shown,
                )
            while not halt.is_set():
                candidates = claimable()
                for work in candidates:
                    if halt.is_set():
                        break
                    log(work.claiming)
                    if work.kind == "run":
                        driving.append(work.id)
                    finished += _drive_work(
                        sessions,
                        work,
                        dispatcher=farm,
                        lease_ttl=lease_ttl,
                        stop=stop,
                        log=log,
                        shown=shown,
                    )
                    if work.kind == "run":
                        driving.remove(work.id)
                if once and not candidates:
                    return finished
                if not candidates:
                    halt.wait(poll_seconds)
            return finished
        except Stopped:
            raise
        except KeyboardInterrupt:
            raise stopped(driving) from None
        finally:
            if own and farm is not None:
                farm.close()


def _drive_one(
    sessions: db.SessionFactory,
    run_id: int,
    *,
    dispatcher: Dispatcher,
    lease_ttl: float,
    stop: threading.Event | None,
    log: Callable[[str], None],
    shown: _RunProgress,
) -> bool:
    """Drive one claimable run to its end; False if another coordinator has it, it was
    cancelled, or ``stop`` ended it (each is logged, none is an error here; a stop by a
    signal is not, since its one line names every run it left)."""
    try:
        with shown.of_run() as progress:
            coordinator = Coordinator(
                sessions=sessions,
                dispatcher=dispatcher,
                lease_ttl=lease_ttl,
                stop=stop,
                progress=progress,
            )
            state = coordinator.run(run_id)
    except CoordinatorStopped as error:
        if received() is None:
            log(str(error))
        return False
    except LeaseError as error:  # taken by another coordinator, cancelled
        log(str(error))
        return False
    log(f"run {run_id}: finished at generation {state.generation}")
    return True


def _drive_work(
    sessions: db.SessionFactory,
    work: Work,
    *,
    dispatcher: Dispatcher,
    lease_ttl: float,
    stop: threading.Event | None,
    log: Callable[[str], None],
    shown: _RunProgress,
) -> bool:
    """Drive a claimed run or job to its end; True only for a run that got there
    (``serve_runs`` counts runs; a job logs its own end)."""
    if work.kind == "job":
        drive_job(sessions, work.id, dispatcher=dispatcher, lease_ttl=lease_ttl, stop=stop, log=log)
        return False
    return _drive_one(
        sessions,
        work.id,
        dispatcher=dispatcher,
        lease_ttl=lease_ttl,
        stop=stop,
        log=log,
        shown=shown,
    )


def _serve_concurrently(
    sessions: db.SessionFactory,
    farm: Dispatcher,
    *,
    runs: RunsAtOnce,
    claimable: Callable[[], list[Work]],
    poll_seconds: float,
    once: bool,
    lease_ttl: float,
    log: Callable[[str], None],
    halt: threading.Event,
    shown: _RunProgress,
) -> int:
    """``serve_runs`` with several runs driven at once, one thread each, as many as
    ``runs`` has room for on the farm's CPUs. Interrupted (a signal), it stops every run,
    waits until each has released its lease, and raises ``Stopped`` naming them."""
    active: dict[tuple[str, int], Future[bool]] = {}
    tasks: dict[tuple[str, int], int] = {}
    finished = 0
    if runs.fixed is None:
        cpus = farm.capacity() if isinstance(farm, RayDispatcher) else 1
        log(
            f"concurrent runs: auto, as many as keep {AUTO_TASKS_PER_CPU} robots a generation "
            f"for each of this farm's {cpus} CPUs ({runs.expected(tasks=200, cpus=cpus)} at "
            "once of the paper's 200-robot runs; see docs/cluster.md)"
        )

    def drive_one(work: Work) -> bool:
        dispatcher = (
            farm.sibling()
            if isinstance(farm, RayDispatcher | ChildProcessDispatcher)
            else LocalDispatcher()
        )
        try:
            return _drive_work(
                sessions,
                work,
                dispatcher=dispatcher,
                lease_ttl=lease_ttl,
                stop=halt,
                log=log,
                shown=shown,
            )
        finally:
            dispatcher.close()

    pool_size = runs.fixed if runs.fixed is not None else AUTO_MAX_RUNS
    with ThreadPoolExecutor(max_workers=pool_size, thread_name_prefix="run") as pool:
        try:
            while True:
                for key, future in list(active.items()):
                    if future.done():
                        del active[key]
                        del tasks[key]
                        if future.exception() is not None:
                            halt.set()  # the other runs stop too, keeping their results
                        finished += int(future.result())  # a database or farm error: raised
                candidates: list[Work] = []
                cpus = farm.capacity() if isinstance(farm, RayDispatcher) else 1
                if not halt.is_set() and runs.room(driving=list(tasks.values()), cpus=cpus):
                    candidates = [w for w in claimable() if w.key not in active]
                    for work in candidates:
                        if not runs.room(driving=list(tasks.values()), cpus=cpus):
                            break
                        log(work.claiming)
                        tasks[work.key] = work.tasks
                        active[work.key] = pool.submit(drive_one, work)
                if not active and (halt.is_set() or (once and not candidates)):
                    return finished
                if not active:
                    halt.wait(poll_seconds)
                elif not candidates:
                    wait(list(active.values()), timeout=poll_seconds, return_when=FIRST_COMPLETED)
        except KeyboardInterrupt:
            halt.set()  # every run stops at once, keeping its results; the pool waits for them
            raise stopped(sorted(i for kind, i in active if kind == "run")) from None
