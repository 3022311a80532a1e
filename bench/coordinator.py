"""``robofarm bench coordinator``: how much of a generation's wall time is the coordinator's
own work (goal: <= 1 %).

A generation on a farm is the workers' time plus whatever the coordinator does itself:
selection and mutation (``ask``/``tell``), writing 200 pending robots, recording 200 results
with 6,000 samples, writing the generation, and its share of dispatching. Timing that with
real simulations would take hours and mostly measure MuJoCo, so the two parts are measured
apart and then combined:

* the coordinator's own time, by driving a real run (the real ``Coordinator`` on a real
  database) with a stand-in dispatcher that answers at once with realistic results: the
  generation's wall time *is* then the coordinator's overhead. Building the fake results
  is timed and taken out, and the coordinator's transactions are timed too, to say how
  much of it is the database;
* one robot's real worker time, once: ``worker.task.run_task`` learning under the run's
  physics preset, exactly what a farm CPU does per robot.

A farm of ``C`` CPUs then needs ``ceil(offspring / C) * per_robot + coordinator`` seconds per
generation. That counts the coordinator's time as if none of it overlapped the workers,
which is pessimistic: results are recorded while the rest of the farm still simulates, so
with several waves per generation only the last wave's share really waits.

Only generations after the initial one count: a generation is timed from one dispatch to
the next, which holds one of each of its steps and none of the initial population's random
genomes. The initial generation and the last one's tail (which waits for the last
diversity) are reported apart. Diversity runs in the coordinator's background thread; its
time is reported, with whether the next dispatch started before it was done.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, ParamSpec, TypeVar

import numpy as np
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from robofarm import db, robot
from robofarm.bench.common import bench_robot
from robofarm.coordinator.config import RunConfig, build_config
from robofarm.coordinator.runner import Coordinator
from robofarm.worker.task import TaskRequest, TaskResult, run_task, unsimulated_result

__all__ = [
    "DEFAULT_POSTGRES_ADMIN",
    "FARM_CPUS",
    "GOAL",
    "StandInDispatcher",
    "bench_coordinator",
    "measure_worker",
    "stand_in_result",
]

GOAL = 0.01
"""The coordinator's share of a generation's wall time the issue asks for."""
FARM_CPUS = (2, 64, 256)
"""This machine, and the farm sizes the docs discuss."""
DEFAULT_POSTGRES_ADMIN = os.environ.get(
    "ROBOFARM_BENCH_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
"""A server URL whose user may create databases; the benchmark makes a fresh one there."""

P = ParamSpec("P")
T = TypeVar("T")


# --------------------------------------------------------------------------- stand-in worker


def stand_in_result(request: TaskRequest, *, node: str = "stand-in") -> TaskResult:
    """A result shaped like ``run_task``'s, without MuJoCo.

    One sample of the robot's real parameter count per evaluation of the budget, so the
    database writes are the real size; values from a generator seeded by the request, so
    the run is deterministic and selection sees varied fitness. A robot without hinges has
    no samples, as with ``run_task``.
    """
    genome = robot.loads(request.genome)
    dimension = len(robot.parameters(genome))
    if dimension == 0:
        return unsimulated_result(request)
    rng = np.random.default_rng(request.seed)
    params: list[list[float]] = rng.random((request.learning_budget, dimension)).tolist()
    fitness: list[float] = rng.gamma(2.0, 0.05, request.learning_budget).tolist()
    best = int(np.argmax(fitness))
    return TaskResult(
        robot_id=request.robot_id,
        fitness=fitness[best],
        learned_params=tuple(params[best]),
        evaluations=request.learning_budget,
        unstable_samples=0,
        samples=tuple((tuple(p), f) for p, f in zip(params, fitness, strict=True)),
        simulation_seconds=0.0,
        optimizer_seconds=0.0,
        wall_seconds=0.0,
        node=node,
    )


@dataclass
class DispatchTiming:
    """One ``run`` call of the stand-in: one generation's dispatch, as the coordinator saw it."""

    started: float
    """When the coordinator asked for the generation's results (its requests were ready)."""
    robots: int = 0
    samples: int = 0
    stand_in_seconds: float = 0.0
    """Building fake results (and sleeping): not the coordinator's time, so taken out."""


class StandInDispatcher:
    """A dispatcher answering every request with ``stand_in_result``, timing each call.

    The results of a call are all built before the first is handed over, so that building
    them never overlaps the coordinator recording them and can be subtracted exactly; they
    then arrive together, as a farm's last wave does. ``sleep_seconds`` before each result
    can emulate a farm (per-robot time / CPUs); the benchmark uses 0, so the coordinator
    never waits and its own work is all that is left.
    """

    def __init__(self, *, sleep_seconds: float = 0.0) -> None:
        if not sleep_seconds >= 0:
            raise ValueError(f"sleep_seconds: must be >= 0, got {sleep_seconds}")
        self.sleep_seconds = sleep_seconds
        self.timings: list[DispatchTiming] = []

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        timing = DispatchTiming(started=time.perf_counter())
        self.timings.append(timing)
        results = [stand_in_result(request) for request in requests]
        timing.stand_in_seconds = time.perf_counter() - timing.started
        for result in results:
            if self.sleep_seconds:
                began = time.perf_counter()
                time.sleep(self.sleep_seconds)
                timing.stand_in_seconds += time.perf_counter() - began
            timing.robots += 1
            timing.samples += len(result.samples)
            yield result

    def close(self) -> None:
        return None


Transaction = tuple[float, float, str]
"""(opened, closed, thread name) of one session: one of the coordinator's transactions."""


def _timed_sessions(engine: Engine, log: list[Transaction]) -> sessionmaker[Session]:
    """``db.session_factory(engine)``, but noting each session's lifetime in ``log``: the
    coordinator opens one session per (retried) transaction, so this is its database time."""

    class TimedSession(Session):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.opened = time.perf_counter()

        def close(self) -> None:
            super().close()
            log.append((self.opened, time.perf_counter(), threading.current_thread().name))

    return sessionmaker(bind=engine, expire_on_commit=False, class_=TimedSession)


class _TimedPool(ThreadPoolExecutor):
    """The coordinator's diversity pool, noting when each computation ran (in its thread)."""

    def __init__(self) -> None:
        super().__init__(max_workers=1, thread_name_prefix="diversity")
        self.intervals: list[tuple[float, float]] = []
        self._lock = threading.Lock()

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        def timed() -> T:
            began = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                with self._lock:
                    self.intervals.append((began, time.perf_counter()))

        return super().submit(timed)


# --------------------------------------------------------------------------- measurements


def measure_worker(
    *, physics: str, duration: float, budget: int, samples: int, seed: int = 0
) -> dict[str, object]:
    """One robot's real learning run, as a farm CPU does it, scaled to ``budget`` samples.

    The robot is the one ``robofarm bench sim`` times (20 modules), so the figures agree.
    The time is the smaller of wall and CPU time: a farm task has its CPU to itself, while
    on a shared machine the wall time mostly measures the neighbours. With
    ``samples < budget`` it is scaled linearly: simulation is linear in the samples, the
    optimizer (a few % of the time) grows faster, so the estimate is a little low, which
    makes the coordinator's share look a little worse, not better.
    """
    genome = bench_robot(seed=seed)
    request = TaskRequest(
        robot_id=0,
        genome=robot.dumps(genome),
        physics=physics,
        duration=duration,
        learning_budget=samples,
        seed=seed,
    )
    cpu = time.process_time()
    result = run_task(request)
    cpu = time.process_time() - cpu
    if result.failed:
        raise RuntimeError(f"worker: the benchmark robot failed to evaluate: {result.error}")
    body = robot.develop(genome)
    measured = min(result.wall_seconds, cpu)
    return {
        "robot": {"modules": body.size, "hinges": body.hinge_count},
        "physics": physics,
        "duration": duration,
        "samples_measured": samples,
        "wall_seconds": round(result.wall_seconds, 3),
        "cpu_seconds": round(cpu, 3),
        "simulation_seconds": round(result.simulation_seconds, 3),
        "optimizer_seconds": round(result.optimizer_seconds, 3),
        "per_robot_seconds": round(measured * budget / samples, 3),
    }


def _median(values: Sequence[float]) -> float:
    return statistics.median(values) if values else 0.0


def _round(values: Sequence[float], digits: int = 4) -> list[float]:
    return [round(v, digits) for v in values]


_WRITER_THREAD = "result-writer"
"""The runner's thread recording results: with the thread that drives the run, the one
whose transactions are the coordinator's own work (the lease heartbeat's and the
diversity thread's run beside it)."""


def _drive(url: str, config: RunConfig) -> dict[str, Any]:
    """Run ``config`` to its end on ``url`` with the stand-in; per-generation timings.

    A generation is measured from one dispatch to the next: that interval holds one of
    each of its steps (recording the results, ``tell``, writing the generation, ``ask``,
    writing the new robots), and excludes the initial population's random genomes.
    """
    engine = db.make_engine(url)
    transactions: list[Transaction] = []
    own_threads = (threading.current_thread().name, _WRITER_THREAD)
    try:
        db.migrate(engine)
        sessions = _timed_sessions(engine, transactions)
        with sessions() as session:
            run_id = db.create_run(
                session, config=config.model_dump(mode="json"), seed=config.seed, name="bench"
            )
            session.commit()
        transactions.clear()
        dispatcher = StandInDispatcher()
        coordinator = Coordinator(sessions=sessions, dispatcher=dispatcher)
        # Swapped before the run (a pool starts its thread on the first submit), to time
        # the diversity computations in the background thread.
        coordinator._diversity_pool.shutdown()
        pool = _TimedPool()
        coordinator._diversity_pool = pool
        started = time.perf_counter()
        coordinator.run(run_id)
        ended = time.perf_counter()
        with db.session_factory(engine)() as session:
            run = db.get_run(session, run_id)
            stats = db.generation_stats(session, run_id)
        dialect = engine.dialect.name
    finally:
        engine.dispose()
    if run is None or run.status != "finished" or run.generation != config.last_generation:
        raise RuntimeError(f"bench: the run did not finish ({run})")
    if any(s.diversity is None or s.diversity_paper is None for s in stats):
        raise RuntimeError("bench: a generation lacks a diversity measure")
    timings = dispatcher.timings
    diversity = sorted(pool.intervals)
    generations = config.last_generation + 1
    if len(timings) != generations or len(diversity) != generations:
        raise RuntimeError(
            f"bench: expected {generations} dispatches and diversity computations, "
            f"saw {len(timings)} and {len(diversity)}"
        )
    starts = [t.started for t in timings]
    own: list[float] = []
    database: list[float] = []
    commits: list[int] = []
    diversity_seconds: list[float] = []
    until_dispatch: list[float] = []
    dispatch_first: list[bool] = []
    for g in range(generations - 1):
        begin, end = starts[g], starts[g + 1]
        own.append(end - begin - timings[g].stand_in_seconds)
        mine = [
            (a, b)
            for a, b, thread in transactions
            if begin <= a < end and thread.startswith(own_threads)
        ]
        database.append(sum(b - a for a, b in mine))
        commits.append(len(mine))
        began, done = diversity[g]
        diversity_seconds.append(done - began)
        until_dispatch.append(end - began)
        dispatch_first.append(end < done)
    return {
        "dialect": dialect,
        "generations": generations - 1,
        "robots_per_generation": timings[0].robots,
        "samples_per_generation": int(_median([float(t.samples) for t in timings])),
        "coordinator_seconds": own,
        "database_seconds": database,
        "transactions": commits,
        "diversity_seconds": diversity_seconds,
        "diversity_to_dispatch_seconds": until_dispatch,
        "dispatch_started_before_diversity_finished": dispatch_first,
        "initial_seconds": starts[0] - started,
        "tail_seconds": ended - starts[-1] - timings[-1].stand_in_seconds,
        "stand_in_seconds": _median([t.stand_in_seconds for t in timings]),
    }


def _ratio(own: float, per_robot: float, offspring: int, cpus: int) -> float:
    """The coordinator's share of a generation on ``cpus`` CPUs, none of it overlapped."""
    return own / (math.ceil(offspring / cpus) * per_robot + own)


def _report(drive: dict[str, Any], per_robot: float, offspring: int) -> dict[str, object]:
    """The figures of one database, for the JSON output."""
    own = _median(drive["coordinator_seconds"])
    database = _median(drive["database_seconds"])
    out: dict[str, object] = {
        "dialect": drive["dialect"],
        "coordinator_seconds_per_generation": round(own, 4),
        "per_robot_worker_seconds": round(per_robot, 3),
    }
    for cpus in FARM_CPUS:
        out[f"ratio_at_{cpus}_cpus"] = round(_ratio(own, per_robot, offspring, cpus), 5)
    out["goal"] = GOAL
    out["meets_goal_at_cpus"] = [
        cpus for cpus in FARM_CPUS if _ratio(own, per_robot, offspring, cpus) <= GOAL
    ]
    out["coordinator_budget_seconds_at_goal"] = {
        f"{cpus}_cpus": round(GOAL / (1 - GOAL) * math.ceil(offspring / cpus) * per_robot, 3)
        for cpus in FARM_CPUS
    }
    out["breakdown_seconds_per_generation"] = {
        "database_transactions": round(database, 4),
        "selection_mutation_and_the_rest": round(own - database, 4),
        "transactions": int(_median([float(n) for n in drive["transactions"]])),
    }
    out["per_generation"] = {
        "coordinator_seconds": _round(drive["coordinator_seconds"]),
        "database_seconds": _round(drive["database_seconds"]),
    }
    out["robots_per_generation"] = drive["robots_per_generation"]
    out["samples_per_generation"] = drive["samples_per_generation"]
    out["generations_measured"] = drive["generations"]
    out["not_counted_seconds"] = {
        "initial_population": round(drive["initial_seconds"], 4),
        "last_generation_and_finish": round(drive["tail_seconds"], 4),
        "stand_in_results_per_generation": round(drive["stand_in_seconds"], 4),
    }
    out["diversity_in_background"] = {
        "seconds_per_generation": round(_median(drive["diversity_seconds"]), 4),
        "per_generation_seconds": _round(drive["diversity_seconds"]),
        "from_its_start_to_next_dispatch_seconds": _round(drive["diversity_to_dispatch_seconds"]),
        "next_dispatch_started_before_it_finished": drive[
            "dispatch_started_before_diversity_finished"
        ],
    }
    return out


def _fresh_postgres(admin_url: str) -> tuple[str, Callable[[], None]]:
    """A new empty database on ``admin_url``'s server, and the function that drops it."""
    name = f"robofarm_bench_{uuid.uuid4().hex[:10]}"
    admin = create_engine(db.parse_url(admin_url), isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{name}"'))
    except OperationalError:
        admin.dispose()
        raise
    url = admin.url.set(database=name).render_as_string(hide_password=False)

    def drop() -> None:
        try:
            with admin.connect() as conn:
                conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        finally:
            admin.dispose()

    return url, drop


def _sqlite(config: RunConfig) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-") as directory:
        return _drive(f"sqlite:///{directory}/bench.sqlite", config)


def bench_coordinator(
    *,
    generations: int = 3,
    postgres_url: str | None = DEFAULT_POSTGRES_ADMIN,
    sqlite: bool = True,
    population: int = 200,
    samples: int = 30,
    physics: str = "fast",
    worker_samples: int | None = None,
    per_robot_seconds: float | None = None,
    seed: int = 0,
) -> dict[str, object]:
    """The coordinator's share of a generation's wall time, per database (module docstring).

    ``postgres_url`` is a server URL allowed to create databases (a fresh one is made and
    dropped; None skips PostgreSQL, an unreachable server is reported, not raised).
    ``worker_samples`` measures the real worker with fewer samples than ``samples`` and
    scales (quicker); ``per_robot_seconds`` skips measuring it.
    """
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 1:
        raise ValueError(f"generations: must be an integer >= 1, got {generations!r}")
    if worker_samples is not None and not 1 <= worker_samples <= samples:
        raise ValueError(f"worker_samples: must lie in [1, {samples}], got {worker_samples}")
    if per_robot_seconds is not None and not per_robot_seconds > 0:
        raise ValueError(f"per_robot_seconds: must be > 0, got {per_robot_seconds}")
    if not sqlite and postgres_url is None:
        raise ValueError("databases: nothing to measure (sqlite False and no postgres_url)")
    config = build_config(
        preset="paper",
        overrides={
            "seed": seed,
            "population_size": population,
            "offspring_size": population,
            "tournament_size": min(20, population),
            "survivor_selection": "elitist",
            "learning_budget": samples,
            "physics": physics,
            "generations": generations,
            "max_evaluations": None,
        },
    )
    out: dict[str, object] = {
        "config": {
            "population_size": config.population_size,
            "offspring_size": config.offspring_size,
            "learning_budget": config.learning_budget,
            "physics": config.physics,
            "duration": config.duration,
            "survivor_selection": config.survivor_selection,
        },
        "host": {"cpus": os.cpu_count(), "load_average": _load()},
        "method": (
            "coordinator: a real run with a stand-in worker that answers at once, from one "
            "dispatch to the next, median over generations after the initial one; worker: "
            "one real robot; generation wall time on C CPUs = ceil(offspring / C) * "
            "per_robot + coordinator, counting none of the coordinator's time as "
            "overlapped (results recorded while other robots still run are in fact hidden)"
        ),
    }
    if per_robot_seconds is None:
        worker = measure_worker(
            physics=physics,
            duration=config.duration,
            budget=samples,
            samples=worker_samples or samples,
            seed=seed,
        )
        per_robot = float(str(worker["per_robot_seconds"]))
        out["worker"] = worker
    else:
        per_robot = per_robot_seconds
        out["worker"] = {"per_robot_seconds": per_robot, "measured": False}
    if sqlite:
        out["sqlite"] = _report(_sqlite(config), per_robot, config.offspring_size)
    if postgres_url is not None:
        try:
            url, drop = _fresh_postgres(postgres_url)
        except OperationalError as error:
            reason = str(error.orig or error).strip().splitlines()[0]
            out["postgres"] = {"skipped": f"cannot create a database there: {reason}"}
        else:
            try:
                drive = _drive(url, config)
            finally:
                drop()
            out["postgres"] = _report(drive, per_robot, config.offspring_size)
    return out


def _load() -> list[float] | None:
    """The machine's load average: how much the timings were shared with others."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None
