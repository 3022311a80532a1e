"""How much of a generation's wall time is the coordinator's own work (goal: <= 1 %).

A generation on a farm is the workers' time plus whatever the coordinator does itself:
selection and mutation (``ask``/``tell``), writing 200 pending robots, recording 200 results
with 6,000 samples, writing the generation, and its share of dispatching. Timing that with
real simulations would take hours and mostly measure MuJoCo, so the two parts are measured
apart and then combined:

* the coordinator's own time, by driving a real run (the real ``Coordinator`` on a real
  database) with a stand-in dispatcher that answers at once with realistic results: the
  generation's wall time *is* then the coordinator's overhead. The stand-in's own time
  (building the fake results) is measured and taken out;
* one robot's real worker time, once: ``worker.task.run_task`` learning under the run's
  physics preset, exactly what a farm CPU does per robot.

A farm of ``C`` CPUs then needs ``ceil(offspring / C) * per_robot + coordinator`` seconds per
generation. That adds the coordinator's time as if none of it overlapped the workers,
which is pessimistic: results are recorded while the rest of the farm still simulates,
so only the last wave's recording and the work between two dispatches (``serial``) really
delay the next generation. Both are reported.

Only generations after the initial one count (the initial population is made from random
genomes, not by mutation, and the claim and the first writes come with it); it and the
final generation's tail (which waits for the last diversity) are reported separately.
"""

from __future__ import annotations

import math
import os
import socket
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
from sqlalchemy import create_engine, text
from sqlalchemy.exc import OperationalError

import db
import robot
from coordinator.config import RunConfig, build_config
from coordinator.runner import Coordinator
from worker.task import TaskRequest, TaskResult, run_task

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
        return TaskResult(
            robot_id=request.robot_id,
            fitness=0.0,
            learned_params=(),
            evaluations=request.learning_budget,
            unstable_samples=0,
            samples=(),
            simulation_seconds=0.0,
            optimizer_seconds=0.0,
            wall_seconds=0.0,
            node=node,
        )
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
    finished: float | None = None
    robots: int = 0
    samples: int = 0
    stand_in_seconds: float = 0.0
    """Building fake results and sleeping: not the coordinator's time, taken out."""
    recording_seconds: float = 0.0
    """Between handing a result over and being asked for the next: the coordinator
    recording it (``record_result``), checking the lease and reporting progress."""


class StandInDispatcher:
    """A dispatcher that answers every request with ``stand_in_result``, timing each call.

    ``sleep_seconds`` per result can emulate a farm (per-robot time / CPUs); the benchmark
    uses 0, so the coordinator never waits and its overhead is all that is left.
    """

    def __init__(self, *, sleep_seconds: float = 0.0) -> None:
        if not sleep_seconds >= 0:
            raise ValueError(f"sleep_seconds: must be >= 0, got {sleep_seconds}")
        self.sleep_seconds = sleep_seconds
        self.timings: list[DispatchTiming] = []

    def run(self, requests: Sequence[TaskRequest]) -> Iterator[TaskResult]:
        timing = DispatchTiming(started=time.perf_counter())
        self.timings.append(timing)
        for request in requests:
            began = time.perf_counter()
            result = stand_in_result(request)
            if self.sleep_seconds:
                time.sleep(self.sleep_seconds)
            handed = time.perf_counter()
            timing.stand_in_seconds += handed - began
            timing.robots += 1
            timing.samples += len(result.samples)
            yield result
            timing.recording_seconds += time.perf_counter() - handed
        timing.finished = time.perf_counter()

    def close(self) -> None:
        return None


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
    With ``samples < budget`` the time is scaled linearly: simulation is linear in the
    samples, the optimizer (a few % of the time) grows faster, so the estimate is a little
    low, which makes the coordinator's share look a little worse, not better.
    """
    from robofarm.benchmarks import bench_robot

    genome = bench_robot(seed=seed)
    request = TaskRequest(
        robot_id=0,
        genome=robot.dumps(genome),
        physics=physics,
        duration=duration,
        learning_budget=samples,
        seed=seed,
    )
    result = run_task(request)
    if result.failed:
        raise ValueError(f"worker: the benchmark robot failed to evaluate: {result.error}")
    body = robot.develop(genome)
    return {
        "robot": {"modules": body.size, "hinges": body.hinge_count},
        "physics": physics,
        "duration": duration,
        "samples_measured": samples,
        "measured_seconds": round(result.wall_seconds, 3),
        "simulation_seconds": round(result.simulation_seconds, 3),
        "optimizer_seconds": round(result.optimizer_seconds, 3),
        "per_robot_seconds": round(result.wall_seconds * budget / samples, 3),
    }


def _median(values: Sequence[float]) -> float:
    return statistics.median(values) if values else 0.0


def _round(values: Sequence[float], digits: int = 4) -> list[float]:
    return [round(v, digits) for v in values]


def _drive(url: str, config: RunConfig) -> dict[str, Any]:
    """Run ``config`` to its end on ``url`` with the stand-in; per-generation timings."""
    engine = db.make_engine(url)
    try:
        db.migrate(engine)
        sessions = db.session_factory(engine)
        with sessions() as session:
            run_id = db.create_run(
                session, config=config.model_dump(mode="json"), seed=config.seed, name="bench"
            )
            session.commit()
        dispatcher = StandInDispatcher()
        coordinator = Coordinator(sessions=sessions, dispatcher=dispatcher)
        # Swapped before the run starts (the pool's thread starts on the first submit).
        coordinator._diversity_pool.shutdown()
        pool = _TimedPool()
        coordinator._diversity_pool = pool
        started = time.perf_counter()
        coordinator.run(run_id)
        ended = time.perf_counter()
        with sessions() as session:
            run = db.get_run(session, run_id)
            stats = db.generation_stats(session, run_id)
        dialect = engine.dialect.name
    finally:
        engine.dispose()
    if run is None or run.status != "finished" or run.generation != config.last_generation:
        raise RuntimeError(f"bench: the run did not finish ({run})")
    if any(s.diversity is None for s in stats):
        raise RuntimeError("bench: a generation has no diversity")
    timings = dispatcher.timings
    diversity = sorted(pool.intervals)
    generations = config.last_generation + 1
    if len(timings) != generations or len(diversity) != generations:
        raise RuntimeError(
            f"bench: expected {generations} dispatches and diversity computations, "
            f"saw {len(timings)} and {len(diversity)}"
        )
    finished = [t.finished for t in timings]
    if any(f is None for f in finished):
        raise RuntimeError("bench: a dispatch did not run to its end")
    ends = [float(f) for f in finished if f is not None]
    own: list[float] = []
    recording: list[float] = []
    serial: list[float] = []
    diversity_seconds: list[float] = []
    dispatch_first: list[bool] = []
    for g in range(1, generations):
        now = timings[g]
        own.append(ends[g] - ends[g - 1] - now.stand_in_seconds)
        recording.append(now.recording_seconds)
        serial.append(now.started - ends[g - 1])
        began, done = diversity[g - 1]
        diversity_seconds.append(done - began)
        dispatch_first.append(now.started < done)
    return {
        "dialect": dialect,
        "generations": generations - 1,
        "robots_per_generation": timings[-1].robots,
        "samples_per_generation": timings[-1].samples,
        "coordinator_seconds": own,
        "recording_seconds": recording,
        "serial_seconds": serial,
        "diversity_seconds": diversity_seconds,
        "dispatch_started_before_diversity_finished": dispatch_first,
        "initial_generation_seconds": ends[0] - started - timings[0].stand_in_seconds,
        "final_tail_seconds": ended - ends[-1],
        "stand_in_seconds_per_generation": _median([t.stand_in_seconds for t in timings[1:]]),
    }


def _report(drive: dict[str, Any], per_robot: float, offspring: int) -> dict[str, object]:
    """The figures of one database, for the JSON output."""
    own = _median(drive["coordinator_seconds"])
    serial = _median(drive["serial_seconds"])
    recording = _median(drive["recording_seconds"])
    out: dict[str, object] = {
        "dialect": drive["dialect"],
        "coordinator_seconds_per_generation": round(own, 4),
        "per_robot_worker_seconds": round(per_robot, 3),
    }
    for cpus in FARM_CPUS:
        workers = math.ceil(offspring / cpus) * per_robot
        out[f"ratio_at_{cpus}_cpus"] = round(own / (workers + own), 5)
    out["goal"] = GOAL
    out["meets_goal_at"] = [
        cpus
        for cpus in FARM_CPUS
        if own / (math.ceil(offspring / cpus) * per_robot + own) <= GOAL
    ]
    # Overlap-aware: the recording of results that arrive while other robots still run
    # is hidden; what delays the next generation is the work between two dispatches plus
    # the recording of the last wave (one wave is min(C, offspring) robots).
    critical: dict[str, float] = {}
    for cpus in FARM_CPUS:
        wave = min(cpus, offspring) / offspring
        delay = serial + wave * recording
        workers = math.ceil(offspring / cpus) * per_robot
        critical[f"ratio_at_{cpus}_cpus"] = round(delay / (workers + delay), 5)
    out["critical_path"] = {
        "serial_seconds_per_generation": round(serial, 4),
        **critical,
    }
    out["breakdown_seconds_per_generation"] = {
        "recording_results": round(recording, 4),
        "between_dispatches": round(serial, 4),
        "other": round(own - recording - serial, 4),
    }
    out["per_generation"] = {
        "coordinator_seconds": _round(drive["coordinator_seconds"]),
        "recording_seconds": _round(drive["recording_seconds"]),
        "between_dispatches_seconds": _round(drive["serial_seconds"]),
    }
    out["robots_per_generation"] = drive["robots_per_generation"]
    out["samples_per_generation"] = drive["samples_per_generation"]
    out["generations_measured"] = drive["generations"]
    out["initial_generation_seconds"] = round(drive["initial_generation_seconds"], 4)
    out["final_tail_seconds"] = round(drive["final_tail_seconds"], 4)
    out["diversity"] = {
        "seconds_per_generation": round(_median(drive["diversity_seconds"]), 4),
        "per_generation_seconds": _round(drive["diversity_seconds"]),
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


def _postgres(admin_url: str, config: RunConfig) -> dict[str, Any]:
    url, drop = _fresh_postgres(admin_url)
    try:
        return _drive(url, config)
    finally:
        drop()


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
    dropped; None skips PostgreSQL). ``worker_samples`` measures the real worker with fewer
    samples than ``samples`` and scales (quicker); ``per_robot_seconds`` skips measuring it.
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
        "host": {"name": socket.gethostname(), "cpus": os.cpu_count()},
    }
    if per_robot_seconds is None:
        worker = measure_worker(
            physics=physics,
            duration=config.duration,
            budget=samples,
            samples=worker_samples or samples,
            seed=seed,
        )
        per_robot = float(worker["per_robot_seconds"])  # type: ignore[arg-type]
        out["worker"] = worker
    else:
        per_robot = per_robot_seconds
        out["worker"] = {"per_robot_seconds": per_robot, "measured": False}
    if sqlite:
        out["sqlite"] = _report(_sqlite(config), per_robot, config.offspring_size)
    if postgres_url is not None:
        out["postgres"] = _report(
            _postgres(postgres_url, config), per_robot, config.offspring_size
        )
    return out
