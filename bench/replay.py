"""A real run replayed on a simulated farm of W CPUs, with and without speculation.

How much of a generation's tail speculation fills depends on how often its guesses are
right, which only evolution itself can say: a guess is wrong when a robot still running
lands above the guessed parent. So the guesses here are real: a finished run of the
paper's evolution (200 robots a generation, tournaments of 20, elitist or generational)
is read back from its database, and each generation is replayed on ``W`` simulated CPUs
exactly as the coordinator dispatches it: longest predicted first, and, when the queue is
empty and a CPU is free, the coordinator's own ``Speculator`` asked for guesses, fed the
generation's real results in the order the simulated farm completes them. A guess counts
only if it equals, field for field, the request the run really made for that robot.

Task times are drawn, with the prediction made for each, from measured (predicted,
measured) pairs scaled to a paper task, as ``bench.farm.project`` draws them; a robot
keeps its draw whether it runs as a guess or later. The busy share is the CPU time of
robots that count (the guessed ones included, wrong guesses not) over W times the wall
time from generation 1's start to the last replayed generation's end, each CPU also
paying the measured round trip per task.
"""

from __future__ import annotations

import heapq
import itertools
import statistics
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from sqlalchemy.orm import Session

from robofarm import db, robot
from robofarm.coordinator.config import RunConfig, build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.evolution import Evolution, EvolutionState, Individual
from robofarm.coordinator.ordering import dispatch_order
from robofarm.coordinator.runner import Coordinator, individual_of, task_request
from robofarm.coordinator.speculation import Speculator
from robofarm.worker.task import TaskRequest


@dataclass(frozen=True, slots=True)
class FinishedRun:
    """What a replay needs of a finished run, generation by generation."""

    evolution: Evolution
    states: tuple[EvolutionState, ...]
    """The population after each generation, ranked best first."""
    born: tuple[tuple[Individual, ...], ...]
    """The robots born in each generation, unevaluated, in breeding order."""
    scores: dict[int, tuple[float, tuple[float, ...]]]
    """Each robot's fitness and learned parameters."""
    requests: dict[int, TaskRequest]
    """The task request the run made for each robot."""


def read_run(session: Session, run_id: int) -> FinishedRun:
    """A finished run, its robots and populations read back as the coordinator reads them
    on a resume (``individual_of``), so that a guess made from them is compared with the
    request the run really made."""
    run = db.get_run(session, run_id)
    if run is None or run.status != "finished":
        raise ValueError(f"run_id: {run_id} is not a finished run")
    config = RunConfig.model_validate(run.config)
    evolution = Evolution(config=config)
    stats = {s.generation: s for s in db.generation_stats(session, run_id)}
    evaluated: dict[int, Individual] = {}
    requests: dict[int, TaskRequest] = {}
    born = []
    for generation in range(run.generation + 1):
        first = evolution.robot_id(generation, 0)
        robots = []
        for row in db.robots_of_generation(session, run_id, generation):
            individual = individual_of(row)
            evaluated[row.robot_id] = individual
            index = row.robot_id - first
            requests[row.robot_id] = task_request(
                config, evolution, generation, index, row.robot_id, row.genome
            )
            robots.append(replace(individual, fitness=None, learned_params=None))
        born.append(tuple(robots))
    states = tuple(
        EvolutionState(
            generation=generation,
            population=tuple(
                evaluated[m.robot_id] for m in db.population(session, run_id, generation)
            ),
            best_so_far=stats[generation].best_so_far,
            evaluations=config.evaluations_after(generation),
        )
        for generation in range(run.generation + 1)
    )
    scores = {
        rid: (i.fitness if i.fitness is not None else 0.0, i.learned_params or ())
        for rid, i in evaluated.items()
    }
    return FinishedRun(
        evolution=evolution, states=states, born=tuple(born), scores=scores, requests=requests
    )


@dataclass(slots=True)
class _Guess:
    request: TaskRequest
    start: float
    end: float


@dataclass(frozen=True, slots=True)
class Replay:
    busy_share: float
    guesses: int
    right: int
    wasted_share: float
    """CPU time of wrong guesses over W times the wall time."""


def replay(
    run: FinishedRun,
    *,
    workers: int,
    pairs: Sequence[tuple[float, float]],
    round_trip: float,
    speculate: bool,
    seed: int,
) -> Replay:
    """Generations 1 to the last, replayed on ``workers`` CPUs (module docstring), the
    share measured up to the end of the one before the last (whose tail the last
    generation's guesses fill); ``pairs`` are (predicted, measured) seconds to draw each
    robot's task from."""
    if workers < 1:
        raise ValueError(f"workers: must be >= 1, got {workers}")
    if len(run.states) < 3:
        raise ValueError("run: needs generations 0 to 2 at least")
    rng = np.random.default_rng(seed)
    drawn = rng.integers(0, len(pairs), size=max(run.requests) + 1)
    predicted = {rid: pairs[int(drawn[rid])][0] for rid in run.requests}
    seconds = {rid: pairs[int(drawn[rid])][1] for rid in run.requests}
    evolution = run.evolution
    config = evolution.config
    last = len(run.states) - 1
    tie = itertools.count()
    events: list[tuple[float, int, bool, int]] = []  # (end, tie, is_guess, robot_id)
    guesses: dict[int, _Guess] = {}  # of the generation after the one being evaluated
    counted: list[tuple[float, float]] = []  # CPU time of robots that count
    lost: list[tuple[float, float]] = []  # of wrong guesses
    now = window = 0.0
    free = workers
    made = right = 0
    for generation in range(1, last + 1):
        truth = {r.robot_id: run.requests[r.robot_id] for r in run.born[generation]}
        running: set[int] = set()
        finished: list[int] = []
        for rid, guess in guesses.items():
            if truth[rid] == guess.request:
                right += 1
                counted.append((guess.start, guess.end))
                if guess.end <= now:
                    finished.append(rid)
                else:
                    running.add(rid)  # carries on as one of this generation's tasks
            else:
                lost.append((guess.start, min(guess.end, now)))
                if guess.end > now:
                    free += 1  # cancelled
        events = [
            (end, n, False, rid)
            for end, n, is_guess, rid in events
            if not is_guess or rid in running
        ]
        heapq.heapify(events)
        guesses = {}
        ids = [rid for rid in truth if rid not in running and rid not in finished]
        order = dispatch_order([predicted[rid] for rid in ids], "longest-first")
        queue = [ids[i] for i in reversed(order)]  # pop() takes the longest predicted
        speculator = None
        if speculate and generation < last:
            speculator = Speculator(
                evolution=evolution,
                before=run.states[generation - 1],
                robots=run.born[generation],
                request_for=partial(_request_for, config, evolution, generation + 1),
            )
            for rid in finished:
                speculator.record(rid, *run.scores[rid])
        remaining = len(running) + len(queue)
        while remaining:
            while free and queue:
                rid = queue.pop()
                free -= 1
                start = now + round_trip
                counted.append((start, start + seconds[rid]))
                heapq.heappush(events, (start + seconds[rid], next(tie), False, rid))
            if speculator is not None and free and not queue:
                for request in speculator.guesses(free):
                    free -= 1
                    start = now + round_trip
                    end = start + seconds[request.robot_id]
                    guesses[request.robot_id] = _Guess(request=request, start=start, end=end)
                    heapq.heappush(events, (end, next(tie), True, request.robot_id))
                    made += 1
            now, _, is_guess, rid = heapq.heappop(events)
            free += 1
            if is_guess:
                continue
            remaining -= 1
            if speculator is not None:
                speculator.record(rid, *run.scores[rid])
        if generation == last - 1:
            window = now
    capacity = workers * window

    def within(spans: Sequence[tuple[float, float]]) -> float:
        return sum(max(0.0, min(end, window) - start) for start, end in spans)

    return Replay(
        busy_share=within(counted) / capacity,
        guesses=made,
        right=right,
        wasted_share=within(lost) / capacity,
    )


def _request_for(
    config: RunConfig, evolution: Evolution, generation: int, child: Individual, index: int
) -> TaskRequest:
    return task_request(
        config, evolution, generation, index, child.robot_id, robot.dumps(child.genome)
    )


EVOLUTION = {"population_size": 200, "offspring_size": 200, "tournament_size": 20}
"""The paper's evolution, whose rankings decide how often a guess is right."""
CHEAP_TASKS = {"learning_budget": 1, "duration": 2.0, "physics": "fast"}
"""Short tasks for the run replayed: its fitness values are what matter, not its times."""
SELECTIONS = ("elitist", "generational")


def finished_run(*, selection: str, quick: bool, seed: int) -> FinishedRun:
    """A real run of the paper's evolution with cheap tasks (the real coordinator, in this
    process, a temporary SQLite database), read back for replays."""
    evolution = (
        EVOLUTION if not quick else {**EVOLUTION, "population_size": 40, "offspring_size": 40}
    )
    config = build_config(
        preset="paper",
        overrides={
            **evolution,
            **CHEAP_TASKS,
            "duration": 0.5 if quick else CHEAP_TASKS["duration"],
            "generations": 3 if quick else 6,
            "max_evaluations": None,
            "survivor_selection": selection,
            "seed": seed,
        },
    )
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-replay-") as tmp:
        engine = db.make_engine(f"sqlite:///{tmp}/replay.sqlite")
        try:
            db.migrate(engine)
            sessions = db.session_factory(engine)
            with sessions() as session:
                run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=seed)
                session.commit()
            Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), speculate=False).run(
                run_id
            )
            with sessions() as session:
                return read_run(session, run_id)
        finally:
            engine.dispose()


def speculation_projection(
    *,
    pairs: Sequence[tuple[float, float]],
    round_trip: float,
    quick: bool,
    seed: int,
    repeats: int = 3,
) -> dict[str, object]:
    """Busy share of one run at 64 and 256 CPUs (scaled to the generation's size when
    ``quick``), longest first alone and with guesses, for each survivor selection;
    ``pairs`` are (predicted, measured) seconds of a paper task."""
    out: dict[str, object] = {}
    for selection in SELECTIONS:
        run = finished_run(selection=selection, quick=quick, seed=seed)
        robots = len(run.born[1])
        generations = len(run.states) - 2  # replayed up to the end of the one before last
        by_farm: dict[str, object] = {}
        for cpus in (64, 256):
            workers = max(1, round(cpus * robots / EVOLUTION["offspring_size"]))
            runs = {
                speculate: [
                    replay(
                        run,
                        workers=workers,
                        pairs=pairs,
                        round_trip=round_trip,
                        speculate=speculate,
                        seed=seed + k,
                    )
                    for k in range(repeats)
                ]
                for speculate in (False, True)
            }
            guessed = runs[True]
            made = sum(r.guesses for r in guessed)
            by_farm[f"{cpus}_cpus"] = {
                "workers": workers,
                "longest_first": round(statistics.fmean(r.busy_share for r in runs[False]), 4),
                "with_guesses": round(statistics.fmean(r.busy_share for r in guessed), 4),
                "guesses_per_generation": round(made / (repeats * generations), 1),
                "right_share": round(sum(r.right for r in guessed) / made, 4) if made else None,
                "wasted_share": round(statistics.fmean(r.wasted_share for r in guessed), 4),
            }
        out[selection] = {"robots_per_generation": robots, "generations": generations, **by_farm}
    return out
