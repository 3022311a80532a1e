"""``robofarm bench farm``: how well a farm's CPUs are used, at 1 and 2 worker CPUs.

Throughput at each count, and the idle time the generation barrier costs.

A real run (the real ``Coordinator``, a real SQLite database, real MuJoCo tasks on an
embedded Ray of ``W`` CPUs) is driven once per worker count with the same seed, so every
count does exactly the same work. A thin wrapper around the dispatcher timestamps each
generation's dispatch and each result's arrival; each result carries its task's own wall
time. Per generation of ``N`` tasks on ``W`` CPUs lasting ``T`` seconds:

* busy = the sum of the tasks' own wall times; idle = ``W * T - busy``;
* barrier idle: with one task per CPU in flight, the last task is submitted when the
  ``(N - W)``-th result arrives, so each of the last ``W`` results frees a CPU that then
  waits for the generation's end: the sum of ``T - arrival`` over those results;
* the rest of the idle time is the round trip between a result and the next task
  (Ray scheduling, the result's transfer, the coordinator's bookkeeping).

Generation 0 includes the start of Ray's worker processes and is reported apart; the
throughput counts the later generations only. ``project`` turns the measured task times
into the model of docs/cluster.md: a generation as list scheduling of its tasks on ``W``
CPUs, with the measured round trip per task, in breeding order ("before") or longest
predicted first ("after", what the coordinator does: ``coordinator.ordering``), each task
drawn with the prediction the coordinator made for it from its parent's measured time.
"""

from __future__ import annotations

import heapq
import statistics
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from sqlalchemy.orm import Session

from robofarm import db, robot
from robofarm.bench.replay import speculation_projection
from robofarm.coordinator.concurrency import RunsAtOnce
from robofarm.coordinator.config import RunConfig, build_config
from robofarm.coordinator.dispatch import Dispatcher, RayDispatcher, SpareCounts
from robofarm.coordinator.ordering import (
    DispatchOrder,
    Parent,
    built_size,
    dispatch_order,
    predicted_seconds,
)
from robofarm.coordinator.runner import Coordinator
from robofarm.worker.task import TaskRequest, TaskResult


@dataclass(frozen=True, slots=True)
class GenerationTiming:
    tasks: int
    workers: int
    wall: float
    busy: float
    barrier_idle: float
    evaluations: int
    task_seconds: tuple[float, ...]

    @property
    def idle(self) -> float:
        return max(0.0, self.workers * self.wall - self.busy)

    @property
    def round_trip_idle(self) -> float:
        return max(0.0, self.idle - self.barrier_idle)

    def as_dict(self) -> dict[str, object]:
        capacity = self.workers * self.wall
        return {
            "tasks": self.tasks,
            "wall_s": round(self.wall, 3),
            "busy_share": round(self.busy / capacity, 4),
            "barrier_idle_share": round(self.barrier_idle / capacity, 4),
            "round_trip_idle_share": round(self.round_trip_idle / capacity, 4),
            "evaluations": self.evaluations,
        }


def barrier_idle(arrivals: Sequence[float], wall: float, workers: int) -> float:
    """CPU-seconds the last ``workers`` results leave idle until the generation ends."""
    tail = sorted(arrivals)[-min(workers, len(arrivals)) :]
    return sum(wall - a for a in tail)


@dataclass
class TimingDispatcher:
    """A dispatcher that also records when each generation's results arrive."""

    inner: Dispatcher
    workers: int
    generations: list[GenerationTiming] = field(default_factory=list)

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        start = time.perf_counter()
        arrivals: list[float] = []
        results: list[TaskResult] = []
        for result in self.inner.run(requests, stop=stop):
            arrivals.append(time.perf_counter() - start)
            results.append(result)
            yield result
        if not results:
            return
        wall = max(arrivals)
        self.generations.append(
            GenerationTiming(
                tasks=len(results),
                workers=self.workers,
                wall=wall,
                busy=sum(r.wall_seconds for r in results),
                barrier_idle=barrier_idle(arrivals, wall, self.workers),
                evaluations=sum(r.evaluations for r in results),
                task_seconds=tuple(r.wall_seconds for r in results),
            )
        )

    def close(self) -> None:
        self.inner.close()


def bench_config(*, quick: bool, seed: int) -> RunConfig:
    """Tasks a few times shorter than a real one (30 samples of 30 s) but the same kind."""
    size = 12 if quick else 50
    return build_config(
        preset="quick",
        overrides={
            "seed": seed,
            "population_size": size,
            "offspring_size": size,
            "tournament_size": 4,
            "learning_budget": 2 if quick else 3,
            "duration": 2.0 if quick else 6.0,
            "generations": 1 if quick else 2,
        },
    )


def predictions(session: Session, run_id: int) -> list[tuple[float, float]]:
    """(predicted, measured) seconds of every task of a generation after the first, the
    prediction as the coordinator made it from the parent's measured time."""
    run = db.get_run(session, run_id)
    if run is None:
        raise ValueError(f"run_id: no run {run_id}")
    generations = [db.robots_of_generation(session, run_id, g) for g in range(run.generation + 1)]
    by_id = {r.robot_id: r for rows in generations for r in rows}
    size_of: dict[int, int] = {}

    def size(robot_id: int) -> int:
        if robot_id not in size_of:
            size_of[robot_id] = built_size(robot.loads(by_id[robot_id].genome))
        return size_of[robot_id]

    pairs = []
    for rows in generations[1:]:
        timed = [r for r in rows if r.wall_seconds is not None and r.parent_id in by_id]
        parents = [
            Parent(size=size(p), wall_seconds=by_id[p].wall_seconds)
            for p in (r.parent_id for r in timed)
            if p is not None
        ]
        guess = predicted_seconds([size(r.robot_id) for r in timed], parents)
        pairs += [(g, float(r.wall_seconds or 0.0)) for g, r in zip(guess, timed, strict=True)]
    return pairs


def _drive(
    workers: int, configs: Sequence[RunConfig]
) -> tuple[list[TimingDispatcher], float, list[tuple[float, float]]]:
    """Drive the runs of ``configs`` at once on an embedded Ray of ``workers`` CPUs, as
    ``robofarm serve --concurrent-runs`` does (several runs share the CPUs through
    ``RayDispatcher.sibling``; a single run uses the farm's own dispatcher). Returns each
    run's timing dispatcher, the wall seconds from the first dispatch to the last result,
    and the (predicted, measured) seconds of their tasks after generation 0."""
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-farm-") as tmp:
        engine = db.make_engine(f"sqlite:///{tmp}/farm.sqlite")
        db.migrate(engine)
        sessions = db.session_factory(engine)
        ids = []
        with sessions() as session:
            for config in configs:
                ids.append(
                    db.create_run(session, config=config.model_dump(mode="json"), seed=config.seed)
                )
            session.commit()
        farm = RayDispatcher(num_cpus=workers)
        inners = [farm] if len(ids) == 1 else [farm.sibling() for _ in ids]
        timers = [TimingDispatcher(inner=inner, workers=workers) for inner in inners]
        start = time.perf_counter()
        try:
            with ThreadPoolExecutor(max_workers=len(ids)) as pool:
                futures = [
                    pool.submit(Coordinator(sessions=sessions, dispatcher=timer).run, run_id)
                    for run_id, timer in zip(ids, timers, strict=True)
                ]
                for future in futures:
                    future.result()
            with sessions() as session:
                pairs = [pair for run_id in ids for pair in predictions(session, run_id)]
        finally:
            wall = time.perf_counter() - start
            for timer in timers:
                timer.close()
            if len(ids) > 1:
                farm.close()  # the siblings above did not own the cluster
            engine.dispose()
    return timers, wall, pairs


def measure(
    workers: int, config: RunConfig
) -> tuple[list[GenerationTiming], list[tuple[float, float]]]:
    """Drive one run of ``config`` on an embedded Ray of ``workers`` CPUs: its generations'
    timings and its tasks' (predicted, measured) seconds."""
    timers, _, pairs = _drive(workers, [config])
    return timers[0].generations, pairs


def measure_concurrent(workers: int, configs: Sequence[RunConfig]) -> tuple[int, float, float]:
    """The runs at once on ``workers`` CPUs: their evaluations, the wall seconds, and the
    busy share of the CPUs over that time."""
    timers, wall, _ = _drive(workers, configs)
    generations = [g for t in timers for g in t.generations]
    busy = sum(g.busy for g in generations)
    return sum(g.evaluations for g in generations), wall, busy / (workers * wall)


def measure_speculation(workers: int, config: RunConfig) -> dict[str, object]:
    """The same run driven twice on a real Ray of ``workers`` CPUs, without guesses and
    with (the coordinator's default): whole-run wall times and what the guesses came to."""
    walls: dict[bool, float] = {}
    counts = SpareCounts()
    for speculate in (False, True):
        with tempfile.TemporaryDirectory(prefix="robofarm-bench-guesses-") as tmp:
            engine = db.make_engine(f"sqlite:///{tmp}/farm.sqlite")
            db.migrate(engine)
            sessions = db.session_factory(engine)
            with sessions() as session:
                run_id = db.create_run(
                    session, config=config.model_dump(mode="json"), seed=config.seed
                )
                session.commit()
            farm = RayDispatcher(num_cpus=workers)
            try:
                started = time.perf_counter()
                Coordinator(sessions=sessions, dispatcher=farm, speculate=speculate).run(run_id)
                walls[speculate] = time.perf_counter() - started
                counts = farm.spare_counts
            finally:
                farm.close()
                engine.dispose()
    return {
        "workers": workers,
        "wall_s_without": round(walls[False], 2),
        "wall_s_with": round(walls[True], 2),
        "speed_up": round(walls[False] / walls[True], 4),
        "guesses_started": counts.started,
        "guesses_adopted": counts.adopted,
        "guesses_discarded": counts.discarded,
    }


def _spearman(pairs: Sequence[tuple[float, float]]) -> float:
    """Rank agreement of the predictions with the measured times."""
    from scipy.stats import spearmanr

    if len(pairs) < 3:
        return float("nan")
    predicted, measured = zip(*pairs, strict=True)
    return float(spearmanr(predicted, measured).statistic)


def _steady(generations: Sequence[GenerationTiming]) -> Sequence[GenerationTiming]:
    """The generations after the first (which starts Ray's workers), if there are any."""
    return generations[1:] or generations


def _throughput(generations: Sequence[GenerationTiming]) -> float:
    steady = _steady(generations)
    return sum(g.evaluations for g in steady) / sum(g.wall for g in steady)


def simulate_generation(durations: Sequence[float], workers: int, round_trip: float) -> float:
    """Wall time of one generation: tasks in order, each to the first free CPU."""
    free = [0.0] * workers
    end = 0.0
    for duration in durations:
        start = heapq.heappop(free) + round_trip
        heapq.heappush(free, start + duration)
        end = max(end, start + duration)
    return end


def project(
    *,
    task_seconds: Sequence[float],
    round_trip: float,
    workers: int,
    tasks_per_generation: int,
    concurrent_runs: int = 1,
    repeats: int = 200,
    seed: int = 0,
    order: DispatchOrder = "as-bred",
    predicted: Sequence[float] | None = None,
) -> float:
    """Expected CPU efficiency (busy / capacity) of ``concurrent_runs`` runs whose
    generations share ``workers`` CPUs, with task times drawn from ``task_seconds``.
    Runs in step is the pessimistic case: their barriers coincide.

    ``longest-first`` sorts each run's tasks by ``predicted`` (drawn with its task: the
    prediction made for it), and the runs take the CPUs in turn, as their dispatchers do
    with a shared budget. ``as-bred`` is breeding order, unrelated to the task times.
    """
    rng = np.random.default_rng(seed)
    pool = np.asarray(task_seconds, dtype=float)
    guesses = pool if predicted is None else np.asarray(predicted, dtype=float)
    if guesses.shape != pool.shape:
        raise ValueError(f"predicted: expected {pool.size} values, got {guesses.size}")
    shares = []
    for _ in range(repeats):
        runs = []
        for _ in range(concurrent_runs):
            drawn = rng.integers(0, pool.size, size=tasks_per_generation)
            ranked = dispatch_order(guesses[drawn].tolist(), order)
            runs.append(pool[drawn][ranked])
        durations = np.stack(runs, axis=1).ravel()  # in turn: each run's 1st, then 2nd, ...
        wall = simulate_generation(durations.tolist(), workers, round_trip)
        shares.append(float(durations.sum()) / (workers * wall))
    return statistics.fmean(shares)


STUDY_RUNS_PER_KIND = 24  # 2 selection schemes x 12 repetitions, with and without learning
STUDY_EVALUATIONS_PER_RUN = 1_000_000
STUDY_CONCURRENT_RUNS = 12
STUDY_TASKS_PER_GENERATION = 200
TASK_KINDS = {"learning_30": 30, "learning_1": 1}
ORDERS: dict[str, DispatchOrder] = {"before": "as-bred", "after": "longest-first"}
GOAL_ONE_RUN_64_CPUS = 0.9


def _runs_at(workers: int) -> dict[str, int]:
    """The concurrent runs projected: one, ``auto``'s choice, 4 and the 12 of a study."""
    auto = RunsAtOnce(fixed=None).expected(tasks=STUDY_TASKS_PER_GENERATION, cpus=workers)
    return {"1_runs": 1, f"auto_{auto}_runs": auto, "4_runs": 4, "12_runs": STUDY_CONCURRENT_RUNS}


def study_projection(
    *,
    task_seconds: Sequence[float],
    predicted: Sequence[float],
    eval_s: float,
    round_trip: float,
) -> dict[str, object]:
    """Efficiency at 64 and 256 CPUs, before (breeding order) and after (longest predicted
    first), and the CPU-hours and wall time of the paper's study.

    ``task_seconds`` is the measured task-time distribution normalised to mean 1,
    ``predicted`` the prediction made for each of those tasks (same unit).
    """
    efficiency: dict[str, dict[str, dict[str, float]]] = {}
    wall_hours: dict[str, dict[str, float]] = {}
    cpu_hours = 0.0
    for kind, samples in TASK_KINDS.items():
        task = samples * eval_s
        scaled = [t * task for t in task_seconds]
        guesses = [p * task for p in predicted]
        efficiency[kind] = {
            label: {
                f"{w}_cpus_{name}": round(
                    project(
                        task_seconds=scaled,
                        predicted=guesses,
                        round_trip=round_trip,
                        workers=w,
                        tasks_per_generation=STUDY_TASKS_PER_GENERATION,
                        concurrent_runs=r,
                        repeats=50 if r > 4 else 200,
                        order=order,
                    ),
                    4,
                )
                for w in (64, 256)
                for name, r in _runs_at(w).items()
            }
            for label, order in ORDERS.items()
        }
        kind_cpu_h = STUDY_RUNS_PER_KIND * STUDY_EVALUATIONS_PER_RUN * eval_s / 3600
        cpu_hours += kind_cpu_h
        for w in (64, 256):
            auto = next(n for n in _runs_at(w) if n.startswith("auto"))
            for label, key in (
                ("before_1_run_at_a_time", f"{w}_cpus_1_runs"),
                ("before_12_runs", f"{w}_cpus_12_runs"),
                ("after_auto", f"{w}_cpus_{auto}"),
                ("after_12_runs", f"{w}_cpus_12_runs"),
            ):
                share = efficiency[kind][label.split("_")[0]][key]
                hours = wall_hours.setdefault(label, {})
                hours[str(w)] = hours.get(str(w), 0.0) + kind_cpu_h / (w * share)
    one_run = efficiency["learning_30"]["after"]["64_cpus_1_runs"]
    return {
        "eval_s": round(eval_s, 4),
        "task_s": {k: round(n * eval_s, 3) for k, n in TASK_KINDS.items()},
        "efficiency": efficiency,
        "goal_one_run_64_cpus": {
            "before": efficiency["learning_30"]["before"]["64_cpus_1_runs"],
            "after": one_run,
            "goal": GOAL_ONE_RUN_64_CPUS,
            "met": one_run >= GOAL_ONE_RUN_64_CPUS,
        },
        "study_cpu_hours": round(cpu_hours),
        "study_wall_hours": {
            label: {w: round(h, 1) for w, h in hours.items()} for label, hours in wall_hours.items()
        },
    }


def _with_guesses(projection: dict[str, object], guesses: dict[str, object]) -> None:
    """The one-run goal judged with guesses: the lower of the two selections' shares."""
    projection["one_run_with_guesses"] = guesses
    goal = projection["goal_one_run_64_cpus"]
    assert isinstance(goal, dict)
    shares = []
    for selection in guesses.values():
        assert isinstance(selection, dict)
        shares.append(float(selection["64_cpus"]["with_guesses"]))
    goal["longest_first"] = goal["after"]
    goal["after"] = min(shares)
    goal["met"] = goal["after"] >= GOAL_ONE_RUN_64_CPUS


def bench_farm(*, quick: bool = False, seed: int = 0) -> dict[str, object]:
    config = bench_config(quick=quick, seed=seed)
    measured = {w: measure(w, config) for w in (1, 2)}
    timings = {w: m[0] for w, m in measured.items()}
    pairs = [pair for m in measured.values() for pair in m[1]]
    throughput = {w: _throughput(g) for w, g in timings.items()}
    # Two runs at once on the 2 CPUs: whole runs, generation 0 included, against the
    # 1-CPU run over its whole length too.
    pair = [config, config.model_copy(update={"seed": config.seed + 1})]
    pair_evaluations, pair_wall, pair_busy = measure_concurrent(2, pair)
    one_all = sum(g.evaluations for g in timings[1]) / sum(g.wall for g in timings[1])
    # The tasks after generation 0 (whose parents were timed), each with its prediction.
    tasks = [t for _, t in pairs]
    mean_task = statistics.fmean(tasks)
    two = _steady(timings[2])
    round_trip = sum(g.round_trip_idle for g in two) / sum(g.tasks for g in two)
    # One 30-s evaluation under the bench's physics, from its own tasks.
    eval_s = mean_task / config.learning_budget * (30.0 / config.duration)
    projection = study_projection(
        task_seconds=[t / mean_task for t in tasks],
        predicted=[p / mean_task for p, _ in pairs],
        eval_s=eval_s,
        round_trip=round_trip,
    )
    # One run with guesses of the next generation (coordinator.speculation): replayed on
    # 64 and 256 CPUs from real runs of the paper's evolution, tasks drawn as above.
    task = TASK_KINDS["learning_30"] * eval_s
    guesses = speculation_projection(
        pairs=[(p / mean_task * task, t / mean_task * task) for p, t in pairs],
        round_trip=round_trip,
        quick=quick,
        seed=seed,
    )
    _with_guesses(projection, guesses)
    return {
        "config": {
            "robots_per_generation": config.offspring_size,
            "learning_budget": config.learning_budget,
            "duration_s": config.duration,
            "physics": config.physics,
            "generations_timed": len(timings[1]) - 1,
        },
        "evaluations_per_s": {str(w): round(t, 3) for w, t in throughput.items()},
        "efficiency": round(throughput[2] / (2 * throughput[1]), 4),
        "two_runs_at_once_on_2_cpus": {
            "evaluations_per_s": round(pair_evaluations / pair_wall, 3),
            "efficiency_vs_1_cpu_whole_run": round(pair_evaluations / pair_wall / (2 * one_all), 4),
            "busy_share": round(pair_busy, 4),
        },
        "generations": {str(w): [g.as_dict() for g in gs] for w, gs in timings.items()},
        "task_s": {
            "mean": round(mean_task, 3),
            "cv": round(statistics.pstdev(tasks) / mean_task, 3),
            "max_over_mean": round(max(tasks) / mean_task, 3),
            "prediction_spearman": round(_spearman(pairs), 3),
        },
        "round_trip_s_per_task": round(round_trip, 4),
        "projection": projection,
        "guesses_on_2_cpus": measure_speculation(2, config),
        "note": (
            "efficiency = throughput(2) / (2 * throughput(1)) over generations after the "
            "first; shares are of W * generation wall time; projections replay the measured "
            "task-time distribution, scaled to a paper task (30 samples or 1, 30 s), as "
            "list scheduling of 200 tasks per run with the measured round trip, R runs in "
            "step sharing the CPUs, before: in breeding order, after: longest predicted "
            "first (each task drawn with the prediction the coordinator made for it); auto "
            "is --concurrent-runs auto's choice; the study is 24 runs of each kind, 1e6 "
            "evaluations each. one_run_with_guesses replays real runs of the paper's "
            "evolution (200 robots, tournaments of 20) on 64 and 256 simulated CPUs with the "
            "coordinator's own guesses of the next generation (bench.replay); the one-run "
            "goal is judged on it (after; longest_first without guesses), the lower of "
            "elitist and generational. guesses_on_2_cpus is one real run on Ray without "
            "and with guesses."
        ),
    }
