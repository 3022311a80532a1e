"""Driving one run from the database: claim it, evaluate, select, record, resume.

The database is the run's memory. Every robot is written as ``pending`` before it is
dispatched and gets its result the moment it returns; a generation's survivors and
statistics are written in one transaction. A coordinator killed at any point is replaced
by one that rebuilds the state from those rows and re-dispatches only what has no result:
because every random choice is keyed by (seed, generation, index), the finished run is
identical to one never interrupted.
"""

from __future__ import annotations

import logging
import os
import queue
import socket
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from typing import NoReturn, TypeVar

from pydantic import ValidationError
from sqlalchemy.orm import Session, sessionmaker

from robofarm import db, robot
from robofarm.coordinator.config import RunConfig
from robofarm.coordinator.dispatch import Dispatcher, RayDispatcher, SpareDispatcher
from robofarm.coordinator.errors import (
    CoordinatorStopped,
    LeaseError,
    OtherPhysics,
    RunCancelled,
    RunFailed,
)
from robofarm.coordinator.evolution import Evolution, EvolutionState, Individual
from robofarm.coordinator.ordering import (
    DISPATCH_ORDERS,
    DispatchOrder,
    Parent,
    built_size,
    dispatch_order,
    predicted_seconds,
)
from robofarm.coordinator.physics import PhysicsGate
from robofarm.coordinator.population_diversity import Diversity, population_diversity
from robofarm.coordinator.speculation import Speculator
from robofarm.worker.stack import Stack, current, differences_of
from robofarm.worker.task import TaskRequest, TaskResult


@dataclass(frozen=True, slots=True)
class Progress:
    """What a progress bar or a log shows while a run goes on.

    Everything counts the whole run, what was recorded before a resume included: a bar
    that wants the rate of this process alone takes the first report's ``evaluations`` as
    its start. ``robots_done`` of ``robots_total`` are the current generation's robots
    with a result, ``run_robots_done`` of ``run_robots_total`` the whole run's.
    ``generation_done`` is set on the one report of a generation whose population and
    statistics are recorded (a log line per generation prints those).
    """

    run_id: int
    generation: int
    last_generation: int
    robots_done: int
    robots_total: int
    evaluations: int
    max_evaluations: int
    best_so_far: float | None
    diversity: float | None
    diversity_paper: float | None
    run_robots_done: int = 0
    run_robots_total: int = 0
    generation_done: bool = False


ProgressCallback = Callable[[Progress], None]
T = TypeVar("T")
log = logging.getLogger(__name__)

STOP_POLL_SECONDS = 0.25
"""How often a coordinator given a ``stop`` event looks at it between lease renewals."""

RESULTS_PER_TRANSACTION = 50
"""At most this many results (1,500 samples with the paper's budget) share a transaction:
enough that commits stop mattering, few enough that SQLite's write lock is never held for
long and a retried transaction redoes little."""


def default_owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


class Heartbeat:
    """Renews a lease in the background (``renew``: one try, True while it is still ours),
    so long evaluations never let it expire; a run's coordinator and a job's use it alike.

    ``halt`` is what the dispatcher watches: set when the lease is ``lost`` (cancelled, or
    taken over) or when the coordinator's owner sets ``interrupt`` (a server shutting down).
    """

    def __init__(
        self,
        renew: Callable[[], bool],
        ttl: float,
        interrupt: threading.Event | None = None,
        *,
        name: str = "lease-heartbeat",
    ) -> None:
        self._renew, self._ttl, self._interrupt = renew, ttl, interrupt
        self._stop = threading.Event()
        self.lost = threading.Event()
        self.halt = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()

    def _loop(self) -> None:
        beat = self._ttl / 3
        tick = beat if self._interrupt is None else min(beat, STOP_POLL_SECONDS)
        due = time.monotonic() + beat
        while not self._stop.wait(tick):
            if self._interrupt is not None and self._interrupt.is_set():
                self.halt.set()
                return
            if time.monotonic() < due:
                continue
            due = time.monotonic() + beat
            try:
                renewed = db.with_retries(self._renew)
            except db.TransientError:
                continue  # the next beat tries again; the lease has ttl/3 slack left
            if not renewed:
                self.lost.set()
                self.halt.set()
                return


class Coordinator:
    def __init__(
        self,
        *,
        sessions: sessionmaker[Session],
        dispatcher: Dispatcher,
        owner: str | None = None,
        lease_ttl: float = 60.0,
        progress: ProgressCallback | None = None,
        stop: threading.Event | None = None,
        order: DispatchOrder = "longest-first",
        speculate: bool = True,
    ) -> None:
        """``stop``, once set, ends ``run`` early with ``CoordinatorStopped``: the results
        already back are kept and the lease is released at once, so that any coordinator
        can carry the run on without waiting for the lease to expire. ``order`` is the
        order of a generation's dispatch (``coordinator.ordering``); ``speculate`` gives
        the CPUs a generation's tail leaves idle guesses of the next generation's robots
        (``coordinator.speculation``; with a dispatcher that takes them, Ray's). Results
        depend on neither."""
        if lease_ttl <= 0:
            raise ValueError(f"lease_ttl: must be > 0 s, got {lease_ttl}")
        if order not in DISPATCH_ORDERS:
            raise ValueError(f"order: expected one of {DISPATCH_ORDERS}, got {order!r}")
        self.order: DispatchOrder = order
        self.speculate = speculate
        self.sessions = sessions
        self.dispatcher = dispatcher
        self.owner = owner or default_owner()
        self.lease_ttl = lease_ttl
        self.patience = db.patience_for(lease_ttl)  # an outage up to the lease costs only time
        self.progress = progress
        self.stop = stop
        self._diversity_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="diversity")
        self._diversity: dict[int, Diversity] = {}
        self._generation_started = time.perf_counter()
        self._fingerprint: str | None = None
        """The physics of the run being driven (None: recorded before stacks were)."""
        self._gate: PhysicsGate | None = None

    # -- database helpers: each call is one short transaction, retried when transient --
    def _tx(self, fn: Callable[[Session], T]) -> T:
        def attempt() -> T:
            with self.sessions() as session:
                out = fn(session)
                session.commit()
                return out

        return db.with_retries(attempt, patience=self.patience)

    def run(self, run_id: int) -> EvolutionState:
        """Drive ``run_id`` to its end (or resume it); returns the final state."""
        claimed = self._tx(lambda s: db.claim_run(s, run_id, self.owner, self.lease_ttl))
        row = self._tx(lambda s: db.get_run(s, run_id))
        if row is None:
            raise LeaseError(f"run {run_id}: no such run in this database")
        if not claimed:
            if row.status in db.TERMINAL_RUN_STATUSES:
                raise LeaseError(f"run {run_id}: is {row.status}, nothing to resume")
            raise LeaseError(
                f"run {run_id}: driven by {row.lease_owner} (lease until "
                f"{row.lease_expires_at:%Y-%m-%d %H:%M:%S} UTC)"
                if row.lease_expires_at is not None
                else f"run {run_id}: driven by another coordinator"
            )
        try:
            config = RunConfig.model_validate(row.config)
            evolution = Evolution(config=config)
        except (ValidationError, ValueError) as error:
            self._fail(run_id, f"its config does not read back: {_first_line(error)}")
        try:
            self._physics_of(run_id, row)
            with Heartbeat(partial(self._renew, run_id), self.lease_ttl, self.stop) as heartbeat:
                state = self._drive(run_id, evolution, heartbeat)
                # Let the background diversity finish first, so that only generations a
                # failed write left without one are computed again here.
                self._diversity_pool.shutdown(wait=True)
                self._catch_up_diversity(run_id)
            self._tx(lambda s: db.set_run_status(s, run_id, "finished"))
        finally:
            if isinstance(self.dispatcher, SpareDispatcher):
                self.dispatcher.discard_spare()  # guesses of a generation that never came
            self._diversity_pool.shutdown(wait=True)
            self._tx(lambda s: db.release_lease(s, run_id, self.owner))
        return state

    def _physics_of(self, run_id: int, row: db.RunRow) -> None:
        """The run's physics for its tasks: a farm sends them to matching nodes only
        (``coordinator.physics``); evaluating here, this process must match it."""
        self._fingerprint = row.fingerprint
        self._gate = None
        if row.fingerprint is None or row.stack is None:
            return  # recorded before stacks: evaluated anywhere, as it always was
        stack = Stack.from_dict(row.stack)
        if isinstance(self.dispatcher, RayDispatcher):

            def note(waiting: str | None) -> None:
                self._tx(lambda s: db.set_run_waiting(s, run_id, waiting))

            self._gate = PhysicsGate(
                fingerprint=row.fingerprint, parts=stack.physics_parts(), note=note
            )
            return
        here = current(native_filter=False)
        if here.fingerprint != row.fingerprint:
            changed = ", ".join(differences_of(stack, here))
            raise OtherPhysics(
                f"run {run_id}: recorded under physics {row.fingerprint}, this machine's is "
                f"{here.fingerprint} (run -> here: {changed}); evaluate it on a farm node "
                "installed from the run's lock, nothing was evaluated"
            )

    def _renew(self, run_id: int) -> bool:
        with self.sessions() as session:
            ok = db.renew_lease(session, run_id, self.owner, self.lease_ttl)
            session.commit()
            return ok

    def _fail(self, run_id: int, reason: str) -> NoReturn:
        """Mark the run failed with ``reason`` (which drops its lease) and raise ``RunFailed``."""
        message = f"run {run_id}: failed: {reason}"
        log.warning("%s", message)
        self._tx(lambda s: db.set_run_status(s, run_id, "failed", error=reason))
        raise RunFailed(message)

    def _drive(self, run_id: int, evolution: Evolution, heartbeat: Heartbeat) -> EvolutionState:
        try:
            state = self._restore(run_id, evolution)
        except robot.GenomeError as error:
            self._fail(run_id, f"a stored genome does not read back: {_first_line(error)}")
        if state is None:
            self._generation_started = time.perf_counter()
            initial = evolution.initial_population()
            evaluated = self._evaluate(run_id, evolution, 0, initial, None, heartbeat)
            state = evolution.start(evaluated)
            self._finish_generation(run_id, evolution, state)
        else:
            self._catch_up_diversity(run_id)
        while not evolution.done(state):
            self._generation_started = time.perf_counter()
            offspring = evolution.ask(state)
            evaluated = self._evaluate(
                run_id, evolution, state.generation + 1, offspring, state, heartbeat
            )
            state = evolution.tell(state, evaluated)
            self._finish_generation(run_id, evolution, state)
        return state

    def _restore(self, run_id: int, evolution: Evolution) -> EvolutionState | None:
        def load(session: Session) -> EvolutionState | None:
            run = db.get_run(session, run_id)
            if run is None or run.generation < 0:
                return None
            members = db.population(session, run_id, run.generation)
            stats = {s.generation: s for s in db.generation_stats(session, run_id)}
            return EvolutionState(
                generation=run.generation,
                population=tuple(individual_of(r) for r in members),
                best_so_far=stats[run.generation].best_so_far,
                evaluations=evolution.config.evaluations_after(run.generation),
            )

        return self._tx(load)

    def _evaluate(
        self,
        run_id: int,
        evolution: Evolution,
        generation: int,
        individuals: Sequence[Individual],
        state: EvolutionState | None,
        heartbeat: Heartbeat,
    ) -> list[Individual]:
        """Write the generation's robots as pending, dispatch those without a result."""
        config = evolution.config
        news = [
            db.NewRobot(
                robot_id=i.robot_id,
                parent_id=i.parent_id,
                generation=generation,
                genome=robot.dumps(i.genome),
            )
            for i in individuals
        ]
        self._tx(lambda s: db.add_robots(s, run_id, news))
        rows = self._tx(lambda s: db.robots_of_generation(s, run_id, generation))
        done = sum(1 for r in rows if r.status != "pending")
        index_of = {i.robot_id: n for n, i in enumerate(individuals)}
        pending = self._in_dispatch_order(
            run_id, [r for r in rows if r.status == "pending"], individuals, state
        )
        requests = [
            task_request(
                config,
                evolution,
                generation,
                index_of[r.robot_id],
                r.robot_id,
                r.genome,
                fingerprint=self._fingerprint,
            )
            for r in pending
        ]
        # The best so far includes this generation's robots recorded before a resume.
        recorded = [r.fitness for r in rows if r.status != "pending" and r.fitness is not None]
        known = ([state.best_so_far] if state is not None else []) + recorded
        best = max(known) if known else None
        self._report(run_id, evolution, generation, done, len(individuals), best)
        writer = _ResultWriter(self._tx, run_id)
        dispatched = False
        speculator = self._speculator(evolution, generation, individuals, state, rows)
        try:
            for result in self._dispatch(requests, heartbeat.halt, speculator):
                writer.put(result)  # written once whoever holds the run now: idempotent
                if heartbeat.halt.is_set():
                    break
                if speculator is not None:
                    speculator.record(result.robot_id, result.fitness, result.learned_params)
                done += 1
                best = result.fitness if best is None else max(best, result.fitness)
                self._report(run_id, evolution, generation, done, len(individuals), best)
            dispatched = not heartbeat.halt.is_set()
        finally:
            # Every result handed over is recorded before this returns or raises, as when
            # each was recorded on arrival; a writer failure while another error is on its
            # way out is only logged, so that the first error is the one raised.
            writer.close(raise_error=dispatched)
        if heartbeat.halt.is_set():
            self._stop_for(run_id, lost=heartbeat.lost.is_set())
        rows = self._tx(lambda s: db.robots_of_generation(s, run_id, generation))
        if rows and all(r.status == "failed" for r in rows):
            first = next((r.error for r in rows if r.error), "no reason recorded")
            self._fail(
                run_id,
                f"none of the {len(rows)} robots of generation {generation} could be "
                f"evaluated (robot {rows[0].robot_id}: {_first_line(first)})",
            )
        by_id = {r.robot_id: r for r in rows}
        # The results come from the database, the run's memory; the genomes need not be
        # parsed back: add_robots stored exactly dumps(genome), and loads(dumps(g)) == g.
        return [individual_of(by_id[i.robot_id], i.genome) for i in individuals]

    def _speculator(
        self,
        evolution: Evolution,
        generation: int,
        individuals: Sequence[Individual],
        state: EvolutionState | None,
        rows: Sequence[db.RobotRow],
    ) -> Speculator | None:
        """Guesses of generation ``generation + 1`` for this generation's tail, when the
        dispatcher takes them; it knows the results recorded before a resume."""
        if not self.speculate or not isinstance(self.dispatcher, SpareDispatcher):
            return None
        config = evolution.config

        def request_for(child: Individual, index: int) -> TaskRequest:
            genome = robot.dumps(child.genome)
            return task_request(
                config,
                evolution,
                generation + 1,
                index,
                child.robot_id,
                genome,
                fingerprint=self._fingerprint,
            )

        speculator = Speculator(
            evolution=evolution, before=state, robots=individuals, request_for=request_for
        )
        for r in rows:
            if r.status != "pending" and r.fitness is not None:
                speculator.record(r.robot_id, r.fitness, r.learned_params or ())
        return speculator

    def _dispatch(
        self,
        requests: Sequence[TaskRequest],
        halt: threading.Event,
        speculator: Speculator | None,
    ) -> Iterator[TaskResult]:
        if isinstance(self.dispatcher, RayDispatcher):
            spare = speculator.guesses if speculator is not None else None
            return self.dispatcher.run(requests, stop=halt, spare=spare, gate=self._gate)
        if speculator is not None and isinstance(self.dispatcher, SpareDispatcher):
            return self.dispatcher.run(requests, stop=halt, spare=speculator.guesses)
        return self.dispatcher.run(requests, stop=halt)

    def _in_dispatch_order(
        self,
        run_id: int,
        pending: list[db.RobotRow],
        individuals: Sequence[Individual],
        state: EvolutionState | None,
    ) -> list[db.RobotRow]:
        """``pending`` in ``self.order``: longest predicted first, from each parent's
        measured wall time in the population it was bred from (``state``)."""
        if self.order == "as-bred" or len(pending) < 2:
            return pending
        measured: dict[int, Parent] = {}
        if state is not None:
            members = self._tx(lambda s: db.population(s, run_id, state.generation))
            genome_of = {m.robot_id: m.genome for m in state.population}
            measured = {
                r.robot_id: Parent(
                    size=built_size(genome_of[r.robot_id]), wall_seconds=r.wall_seconds
                )
                for r in members
                if r.robot_id in genome_of
            }
        by_id = {i.robot_id: i for i in individuals}
        sizes = [built_size(by_id[r.robot_id].genome) for r in pending]
        parents = [measured.get(r.parent_id) if r.parent_id is not None else None for r in pending]
        predicted = predicted_seconds(sizes, parents)
        return [pending[i] for i in dispatch_order(predicted, self.order)]

    def _stop_for(self, run_id: int, *, lost: bool) -> None:
        """The run must stop here: say whether a user cancelled it, another coordinator
        took it (``lost``), or this coordinator's owner asked it to stop."""
        run = self._tx(lambda s: db.get_run(s, run_id))
        if run is not None and run.status == "cancelled":
            raise RunCancelled(f"run {run_id}: cancelled; its tasks were cancelled too")
        if lost:
            raise LeaseError(f"run {run_id}: lease lost to another coordinator")
        raise CoordinatorStopped(
            f"run {run_id}: this coordinator was stopped; the run is left to be resumed"
        )

    def _finish_generation(self, run_id: int, evolution: Evolution, state: EvolutionState) -> None:
        summary = state.summary()
        members = [(ind.robot_id, rank) for rank, ind in enumerate(state.population)]
        stats = db.GenerationStats(
            best=summary.best,
            mean=summary.mean,
            std=summary.std,
            best_so_far=summary.best_so_far,
            wall_seconds=time.perf_counter() - self._generation_started,
        )
        self._tx(
            lambda s: db.write_generation(
                s, run_id, state.generation, members, stats, summary.evaluations
            )
        )
        genomes = [i.genome for i in state.population]
        future = self._diversity_pool.submit(population_diversity, genomes)
        future.add_done_callback(partial(self._store_diversity, run_id, state.generation))
        config = evolution.config
        evaluated = config.population_size if state.generation == 0 else config.offspring_size
        self._report(
            run_id,
            evolution,
            state.generation,
            evaluated,  # the generation's robots: with P != O not its population's size
            evaluated,
            state.best_so_far,
            generation_done=True,
        )

    def _store_diversity(self, run_id: int, generation: int, future: Future[Diversity]) -> None:
        value = future.result()
        self._diversity[generation] = value
        self._tx(lambda s: db.set_diversity(s, run_id, generation, value.zss, paper=value.paper))

    def _catch_up_diversity(self, run_id: int) -> None:
        """Generations whose diversity a killed coordinator never wrote, or whose paper
        measure was not stored yet (recorded before it existed)."""
        missing = self._tx(lambda s: db.generations_missing_diversity(s, run_id))
        for generation in missing:
            rows = self._tx(partial(db.population, run_id=run_id, generation=generation))
            value = population_diversity([robot.loads(r.genome) for r in rows])
            self._diversity[generation] = value
            store = partial(
                db.set_diversity,
                run_id=run_id,
                generation=generation,
                value=value.zss,
                paper=value.paper,
            )
            self._tx(store)

    def _report(
        self,
        run_id: int,
        evolution: Evolution,
        generation: int,
        done: int,
        total: int,
        best: float | None,
        *,
        generation_done: bool = False,
    ) -> None:
        if self.progress is None:
            return
        config = evolution.config
        used = config.evaluations_after(generation - 1) if generation > 0 else 0
        used += done * config.learning_budget
        before = config.population_size + (generation - 1) * config.offspring_size
        latest = max(self._diversity) if self._diversity else None
        self.progress(
            Progress(
                run_id=run_id,
                generation=generation,
                last_generation=config.last_generation,
                robots_done=done,
                robots_total=total,
                evaluations=used,
                max_evaluations=config.evaluations_after(config.last_generation),
                best_so_far=best,
                diversity=self._diversity[latest].zss if latest is not None else None,
                diversity_paper=self._diversity[latest].paper if latest is not None else None,
                run_robots_done=(before if generation > 0 else 0) + done,
                run_robots_total=config.population_size
                + config.last_generation * config.offspring_size,
                generation_done=generation_done,
            )
        )


class _ResultWriter:
    """Records a generation's results in a background thread, several per transaction.

    One transaction per result costs a connection check and a commit (a disk flush) each:
    on PostgreSQL about half the coordinator's time per generation, during which it did not
    collect the next result. Here the coordinator only hands results over; they are written
    as they queue up, all waiting ones (up to ``RESULTS_PER_TRANSACTION``) in one retried
    transaction, so results that arrive together (a farm's wave finishing) share a commit,
    and writing overlaps collecting. Nothing changes in what is stored, or for a killed
    coordinator: a result handed over but not yet committed is re-dispatched on resume like
    one still in flight, and gives the same result.
    """

    def __init__(
        self, tx: Callable[[Callable[[Session], list[bool]]], list[bool]], run_id: int
    ) -> None:
        self._tx = tx
        self._run_id = run_id
        self._queue: queue.SimpleQueue[TaskResult | None] = queue.SimpleQueue()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="result-writer")
        self._loop = self._pool.submit(self._write_all)
        self._raised = False

    def put(self, result: TaskResult) -> None:
        """Queue ``result``; raises here if writing an earlier one failed."""
        if self._loop.done():
            self._raised = True
            self._loop.result()
        self._queue.put(result)

    def close(self, *, raise_error: bool = True) -> None:
        """Wait until every queued result is written and stop the thread; then raise the
        error that stopped the writing, if any (``raise_error``) or log it."""
        self._queue.put(None)
        error = self._loop.exception()
        self._pool.shutdown(wait=True)
        if error is None or self._raised:
            return
        if raise_error:
            raise error
        log.warning("recording results failed as well: %r", error)

    def _write_all(self) -> None:
        stopping = False
        while not stopping:
            batch: list[TaskResult] = []
            item = self._queue.get()
            while True:
                if item is None:
                    stopping = True
                    break
                batch.append(item)
                if len(batch) == RESULTS_PER_TRANSACTION:
                    break
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
            if batch:
                self._tx(partial(_record, run_id=self._run_id, results=tuple(batch)))


def task_request(
    config: RunConfig,
    evolution: Evolution,
    generation: int,
    index: int,
    robot_id: int,
    genome: str,
    *,
    fingerprint: str | None = None,
) -> TaskRequest:
    """The task of robot ``index`` of ``generation``: its seeds come from its place alone;
    ``fingerprint`` is the run's physics, which only a matching node evaluates."""
    return TaskRequest(
        fingerprint=fingerprint,
        robot_id=robot_id,
        genome=genome,
        physics=config.physics,
        terrain=config.terrain,
        duration=config.duration,
        learning_budget=config.learning_budget,
        seed=evolution.learning_seed(generation, index),
    )


def _record(session: Session, *, run_id: int, results: Sequence[TaskResult]) -> list[bool]:
    return db.record_results(session, run_id, [(r.robot_id, _row(r)) for r in results])


def individual_of(row: db.RobotRow, genome: robot.Genome | None = None) -> Individual:
    """The evaluated robot of ``row``; ``genome``, if given, is ``loads(row.genome)``."""
    if row.fitness is None:
        raise ValueError(f"robot {row.robot_id}: has no result yet")
    return Individual(
        robot_id=row.robot_id,
        parent_id=row.parent_id,
        generation=row.generation,
        genome=robot.loads(row.genome) if genome is None else genome,
        fitness=row.fitness,
        learned_params=tuple(row.learned_params or ()),
    )


def _first_line(error: BaseException | str) -> str:
    """The reason in one line: each field and rule of a validation error, else the
    message's first line (bounded, since it is stored and shown)."""
    if isinstance(error, ValidationError):
        text = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or 'config'}: {e['msg']}" for e in error.errors()
        )
    else:
        text = str(error).strip()
    return (text.splitlines() or [type(error).__name__])[0][:500]


def _row(result: TaskResult) -> db.RobotResult:
    return db.RobotResult(
        fitness=result.fitness,
        learned_params=list(result.learned_params),
        evaluations=result.evaluations,
        unstable_samples=result.unstable_samples,
        samples=[(list(p), f) for p, f in result.samples],
        simulation_seconds=result.simulation_seconds,
        optimizer_seconds=result.optimizer_seconds,
        wall_seconds=result.wall_seconds,
        node=result.node,
        failed=result.failed,
        error=result.error,
        sample_zeroed_by=list(result.sample_zeroed_by),
        fingerprint=result.fingerprint,
    )
