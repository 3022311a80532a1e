"""Getting robots evaluated: in this process, or as Ray tasks on a farm.

Both dispatchers yield results as they complete, in whatever order; the coordinator records
each one the moment it arrives, and determinism never depends on that order.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from robofarm.coordinator.errors import FarmError
from robofarm.coordinator.node import ensure_local_token
from robofarm.coordinator.physics import PhysicsGate, no_match, node_resources, task_resources
from robofarm.coordinator.rayenv import apply_cluster_env
from robofarm.coordinator.stops import Stops, run_farm_task
from robofarm.worker import numerics
from robofarm.worker.stack import OtherPhysicsError, current
from robofarm.worker.task import TaskRequest, TaskResult, failed_result, run_task

log = logging.getLogger(__name__)


class _Refused(Exception):
    """A node refused a task: its physics is not the run's (``OtherPhysicsError``)."""


class Dispatcher(Protocol):
    """Yields results as they complete; stops early, dropping the rest, once ``stop`` is set."""

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]: ...

    def close(self) -> None: ...


Spare = Callable[[int], Sequence[TaskRequest]]
"""Up to that many requests to run on CPUs that would otherwise be idle: guesses of the
next generation's robots (``coordinator.speculation``)."""


@runtime_checkable
class SpareDispatcher(Protocol):
    """A dispatcher that can fill idle CPUs with guesses (``Spare``) and hand a guess's
    result over when a later ``run`` asks for exactly that request."""

    def run(
        self,
        requests: Sequence[TaskRequest],
        *,
        stop: threading.Event | None = None,
        spare: Spare | None = None,
    ) -> Iterator[TaskResult]: ...

    def discard_spare(self) -> None: ...


@dataclass
class SpareCounts:
    """What the guesses came to: started, handed over (the robot was the one guessed),
    and thrown away (cancelled or finished unasked)."""

    started: int = 0
    adopted: int = 0
    discarded: int = 0


def one_at_a_time(
    requests: Sequence[TaskRequest],
    stop: threading.Event | None,
    evaluate: Callable[[TaskRequest], TaskResult | None],
) -> Iterator[TaskResult]:
    """Each request evaluated in turn, ``stop`` looked at before each; ``evaluate``
    returning None (a stop that cut its robot short) ends it there."""
    for request in requests:
        if stop is not None and stop.is_set():
            return
        result = evaluate(request)
        if result is None:
            return
        yield result


class LocalDispatcher:
    """Evaluates in the calling process, one robot after another (tests, benchmarks)."""

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        return one_at_a_time(requests, stop, run_task)

    def close(self) -> None:
        return None


# One thread per task: a task is one CPU, and BLAS/OpenMP pools would fight over it.
# And numpy's loops and OpenBLAS's kernel pinned (``worker.numerics``) from the worker
# process's start: a task's arguments reach it through pickle, which imports numpy before
# robofarm could pin it, on any node, however it was started (a bare ``ray start`` too).
TASK_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    **numerics.pinned_env(),
}


class CpuSlots:
    """The farm's CPUs as one budget of tasks in flight, shared by the dispatchers of every
    run a process drives at once.

    A run at its generational barrier holds only its last few tasks; with a shared budget
    the CPUs it frees go to the other runs' queues at once, and the farm never holds more
    tasks than CPUs (a task beyond that would queue on the driver's node, see
    ``RayDispatcher``). ``capacity`` is asked again at every ``take``, so nodes that join
    or leave change the budget. It is asked outside the lock: while a cluster's head
    shuts down (a Slurm job cancelled) the question can take seconds, and a run holding
    the lock for it would keep every other run from giving its slots back and stopping.

    Guesses of a run's next generation (``SpareDispatcher``) come last: they get only
    slots no run's robots are waiting for, and give theirs back (cancelled by the
    dispatcher that started them, within its next wait) as soon as some run's robots are
    short, so that several runs at once lose nothing to them.
    """

    def __init__(self, *, capacity: Callable[[], int]) -> None:
        self._capacity = capacity
        self._used = 0
        self._guessing = 0
        """Slots held by guesses (``SpareDispatcher``): the first to give way."""
        self._reclaim = 0
        """Slots a run's own robots are short of while guesses hold some."""
        self._changed = threading.Condition()

    def take(self, wanted: int) -> int:
        """Up to ``wanted`` slots for a run's own robots, as many as are free now (maybe
        0). Short of slots while guesses hold some, it asks those back (``reclaim``)."""
        if wanted <= 0:
            return 0
        capacity = self._capacity()  # outside the lock: a dying cluster may answer late
        with self._changed:
            free = max(0, capacity - self._used)
            granted = min(wanted, free)
            self._used += granted
            if granted == wanted:
                self._reclaim = 0  # whoever else is still short says so again at its next take
            elif self._guessing:
                self._reclaim = min(self._guessing, max(self._reclaim, wanted - granted))
            return granted

    def take_spare(self, wanted: int) -> int:
        """Up to ``wanted`` free slots for guesses, none while any run's robots wait."""
        if wanted <= 0:
            return 0
        capacity = self._capacity()
        with self._changed:
            if self._reclaim:
                return 0
            granted = min(wanted, max(0, capacity - self._used))
            self._used += granted
            self._guessing += granted
            return granted

    def give_spare(self, count: int) -> None:
        """Slots of guesses that ended (done, cancelled, or given back)."""
        self._forget_guesses(count)
        self.give(count)

    def adopt_spare(self, count: int) -> None:
        """Slots of running guesses that turned out right: now a run's own robots'."""
        self._forget_guesses(count)

    def _forget_guesses(self, count: int) -> None:
        with self._changed:
            self._guessing = max(0, self._guessing - count)
            # Never more asked back than guesses hold: a claim left over once they are
            # gone would keep every new guess out for good.
            self._reclaim = min(self._reclaim, self._guessing)

    def reclaim(self, held: int) -> int:
        """How many of the ``held`` guesses of the caller to cancel now, for runs whose
        robots are short of slots."""
        with self._changed:
            back = min(held, self._reclaim)
            self._reclaim -= back
            return back

    def give(self, count: int) -> None:
        if count <= 0:
            return
        with self._changed:
            self._used = max(0, self._used - count)
            self._changed.notify_all()

    def wait(self, timeout: float) -> None:
        """Until some slot is given back, or ``timeout``."""
        with self._changed:
            self._changed.wait(timeout)

    @property
    def used(self) -> int:
        with self._changed:
            return self._used


CAPACITY_SECONDS = 2.0
"""How long the farm's CPU count is taken as known between two questions. Each question
goes through Ray's global state accessor, which aborts the driver when the cluster's head
dies while the question is in flight (``global_state_accessor.h``: "Check failed: status
Status not OK: RpcError ... CANCELLED"), as when a Slurm job is cancelled; asked at every
``CpuSlots.take``, several times a second, it met that moment in a test."""


def _restore_sigterm(handler: object) -> None:
    """Put back a SIGTERM handler the caller had installed (``robofarm.coordinator.stopping``'s, a
    clean stop) in place of the one ``ray.init`` sets, which exits at once (``sys.exit``);
    putting a handler in from Python also takes SIGTERM from Ray's C++ failure handler,
    which prints a stack dump for it as for a crash. Without a handler of the caller's
    (the default action) Ray's stays."""
    if not callable(handler) or threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, handler)


class RayDispatcher:
    """Ray tasks, one CPU each, a bounded number in flight, streamed with ``ray.wait``.

    Ray retries a task whose worker process or node dies (``max_retries``); an exception
    raised inside the task is not retried (it would fail again) and becomes a failed robot.

    At most one task per CPU of the cluster is in flight by default: a task submitted
    beyond that queues on the driver's own node and runs there, so a node that joins (or
    a node with free CPUs) would get no work while the head's queue drains.
    """

    def __init__(
        self,
        *,
        address: str | None = None,
        num_cpus: int | None = None,
        max_retries: int = 3,
        in_flight_per_cpu: int = 1,
        wait_timeout: float = 1.0,
        slots: CpuSlots | None = None,
        stops: Stops | None = None,
    ) -> None:
        import ray

        if max_retries < 0:
            raise ValueError(f"max_retries: must be >= 0, got {max_retries}")
        if num_cpus is not None and num_cpus < 1:
            raise ValueError(f"num_cpus: must be >= 1, got {num_cpus}")
        if in_flight_per_cpu < 1:
            raise ValueError(f"in_flight_per_cpu: must be >= 1, got {in_flight_per_cpu}")
        self._ray = ray
        self._owns_cluster = False
        if not ray.is_initialized():
            # Before ray.init: the processes it starts inherit this environment.
            apply_cluster_env(os.environ)
            caller_sigterm = signal.getsignal(signal.SIGTERM)
            address = address or os.environ.get("RAY_ADDRESS") or None
            runtime_env = {"env_vars": TASK_ENV}
            if address is None:
                # Embedded: a local Ray of this machine's (or num_cpus) CPUs, on loopback,
                # advertising this machine's physics as a node of a farm does.
                here = current(native_filter=False)
                ensure_local_token(os.environ)
                ray.init(
                    runtime_env=runtime_env,
                    log_to_driver=False,
                    configure_logging=False,
                    include_dashboard=False,
                    num_cpus=num_cpus,
                    resources=node_resources(here.fingerprint),
                    labels=here.labels(),
                    _node_ip_address="127.0.0.1",
                )
            else:
                try:
                    ray.init(
                        address=address,
                        runtime_env=runtime_env,
                        log_to_driver=False,
                        configure_logging=False,
                    )
                except ray.exceptions.AuthenticationError as error:
                    reason = str(error).strip().splitlines()[0]
                    raise FarmError(
                        f"ray cluster at {address} refused this process ({reason}); give it "
                        "the cluster's token with RAY_AUTH_TOKEN or RAY_AUTH_TOKEN_PATH"
                    ) from None
                except ConnectionError as error:
                    raise FarmError(f"ray cluster at {address}: cannot connect ({error})") from None
            self._owns_cluster = True
            _restore_sigterm(caller_sigterm)
        self._max_retries = max_retries
        self._remote = ray.remote(num_cpus=1, max_retries=max_retries)(run_farm_task)
        self._stops = stops if stops is not None else Stops(ray)
        self._stops.start()  # its worker starts in the background, before the tasks'
        self._in_flight_per_cpu = in_flight_per_cpu
        self._shared = slots is not None
        # Shared: look for results more often, so a slot another run frees is used soon.
        self._wait_timeout = min(wait_timeout, 0.2) if self._shared else wait_timeout
        self._known_capacity = (-CAPACITY_SECONDS, 0)
        self.slots = slots if slots is not None else CpuSlots(capacity=self._recent_capacity)
        self._pending: dict[Any, TaskRequest] = {}
        self._spare: dict[Any, TaskRequest] = {}
        """Guesses in flight, kept across ``run`` calls."""
        self._spare_done: dict[int, tuple[TaskRequest, TaskResult]] = {}
        """Finished guesses, request and result by robot id, until asked for."""
        self.spare_counts = SpareCounts()
        self._gate: PhysicsGate | None = None
        self._blocked: str | None = None
        """The gate's last note: why no node matches the run's physics (None: some does)."""
        self._looked = -1e9

    def sibling(self) -> RayDispatcher:
        """A dispatcher for another run on the same cluster, sharing this one's CPU budget.
        It does not own the cluster: closing it cancels only its own tasks."""
        return RayDispatcher(
            max_retries=self._max_retries,
            in_flight_per_cpu=self._in_flight_per_cpu,
            slots=self.slots,
            stops=self._stops,
        )

    def _recent_capacity(self) -> int:
        """``capacity``, asked again once it is ``CAPACITY_SECONDS`` old."""
        at, known = self._known_capacity
        now = time.monotonic()
        if now - at >= CAPACITY_SECONDS:
            known = self.capacity()
            self._known_capacity = (now, known)
        return known

    def capacity(self) -> int:
        """Tasks the cluster can run at once: its CPUs times ``in_flight_per_cpu``."""
        cpus = int(self._ray.cluster_resources().get("CPU", 1))
        return max(1, cpus * self._in_flight_per_cpu)

    def run(
        self,
        requests: Sequence[TaskRequest],
        *,
        stop: threading.Event | None = None,
        spare: Spare | None = None,
        gate: PhysicsGate | None = None,
    ) -> Iterator[TaskResult]:
        """The results of ``requests`` as they complete. With ``spare``, CPUs left idle
        once every request is out are given guesses (``SpareDispatcher``), still running
        when this returns; a later call gets a guess's result for a request equal to it.
        With ``gate`` (the run's physics), nothing is sent while no node of the farm has
        it: the gate is told why, once, and told None when a node that has it joins."""
        self._gate = gate
        ready, queue = self._adopt(requests)
        yield from ready
        queue.reverse()
        yield from self._stream(queue, stop, spare)

    def _adopt(self, requests: Sequence[TaskRequest]) -> tuple[list[TaskResult], list[TaskRequest]]:
        """Take over the guesses equal to ``requests`` (finished: their results; running:
        as this call's own tasks), discard every other guess; the rest to send."""
        ready: list[TaskResult] = []
        queue: list[TaskRequest] = []
        running = {request.robot_id: (ref, request) for ref, request in self._spare.items()}
        for request in requests:
            guessed, done = self._spare_done.get(request.robot_id, (None, None))
            if done is not None and guessed == request:
                del self._spare_done[request.robot_id]
                self.spare_counts.adopted += 1
                ready.append(done)
                continue
            ref, guessed = running.get(request.robot_id, (None, None))
            if ref is not None and guessed == request:
                del self._spare[ref]
                self._pending[ref] = request  # its CPU slot goes with it
                self.slots.adopt_spare(1)
                self.spare_counts.adopted += 1
                continue
            queue.append(request)
        self.discard_spare()
        return ready, queue

    def _stream(
        self, queue: list[TaskRequest], stop: threading.Event | None, spare: Spare | None
    ) -> Iterator[TaskResult]:
        ray = self._ray
        while queue or self._pending:
            if stop is not None and stop.is_set():
                self.cancel()  # a stopped run frees the farm's CPUs at once
                return
            if queue and self._no_node_matches():
                if not self._pending:
                    (stop or threading.Event()).wait(self._wait_timeout)
                    continue
            else:
                for _ in range(self.slots.take(len(queue))):
                    request = queue.pop()
                    self._pending[self._submit(request)] = request
            if self._spare:
                self._give_way(self.slots.reclaim(len(self._spare)))
            if not queue and spare is not None:
                self._fill(spare)
            if not self._pending:
                self.slots.wait(self._wait_timeout)  # every CPU busy with other runs' tasks
                continue
            waiting = [*self._pending, *self._spare]
            ready, _ = ray.wait(waiting, num_returns=1, timeout=self._wait_timeout)
            for ref in ready:
                if ref in self._spare:
                    self._keep_guess(ref)
                    continue
                request = self._pending.pop(ref)
                self.slots.give(1)
                try:
                    result = self._result(ref, request)
                except _Refused as refused:
                    queue.append(request)  # nothing of it recorded; sent again
                    self._say(str(refused))
                    (stop or threading.Event()).wait(self._wait_timeout)
                    continue
                if result is not None:
                    yield result

    def _submit(self, request: TaskRequest) -> Any:
        if request.fingerprint is None:
            return self._remote.remote(request)
        return self._remote.options(resources=task_resources(request.fingerprint)).remote(request)

    def _no_node_matches(self) -> bool:
        """Whether no live node has the run's physics (looked up at most every 2 s)."""
        if self._gate is None:
            return False
        now = time.monotonic()
        if now - self._looked >= 2.0:
            self._looked = now
            self._say(no_match(self._gate, self._ray.nodes()))  # type: ignore[no-untyped-call]
        return self._blocked is not None

    def _say(self, note: str | None) -> None:
        """Tell the gate (and the log) why the run waits, each change once."""
        if note == self._blocked:
            return
        self._blocked = note
        if note is not None:
            log.warning("%s", note)
        elif self._gate is not None:
            log.info("a node with the run's physics %s is there again", self._gate.fingerprint)
        if self._gate is not None:
            self._gate.note(note)

    def _fill(self, spare: Spare) -> None:
        """Every free CPU slot given a guess, as far as there are guesses."""
        free = self.slots.take_spare(1 << 30)
        if free == 0:
            return
        guesses = list(spare(free))[:free]
        self.slots.give_spare(free - len(guesses))
        for request in guesses:
            self._spare[self._submit(request)] = request
        self.spare_counts.started += len(guesses)

    def _give_way(self, count: int) -> None:
        """Cancel the ``count`` newest guesses: another run's robots need their CPUs."""
        newest = list(self._spare)[len(self._spare) - count :]
        for ref in newest:
            del self._spare[ref]
            self.spare_counts.discarded += 1
        self._stops.stop(newest)
        self.slots.give_spare(count)

    def _keep_guess(self, ref: Any) -> None:
        request = self._spare.pop(ref)
        self.slots.give_spare(1)
        try:
            result = self._result(ref, request)
        except _Refused:
            return  # a refused guess is only a guess not made
        if result is not None:
            self._spare_done[request.robot_id] = (request, result)

    def _result(self, ref: Any, request: TaskRequest) -> TaskResult | None:
        ray = self._ray
        try:
            result: TaskResult | None = ray.get(ref)  # None: a task stopped (never read)
        except ray.exceptions.RayTaskError as error:
            if isinstance(error.cause, OtherPhysicsError):
                raise _Refused(f"a node refused the task: {error.cause}") from None
            return failed_result(request, f"task raised: {error.cause!r}")
        except ray.exceptions.TaskCancelledError:
            return None
        return result

    def discard_spare(self) -> None:
        """Drop every guess: stop those running, forget the finished ones."""
        self._stops.stop(self._spare)
        self.slots.give_spare(len(self._spare))
        self.spare_counts.discarded += len(self._spare) + len(self._spare_done)
        self._spare.clear()
        self._spare_done.clear()

    def cancel(self) -> None:
        """Stop the tasks in flight, freeing their CPUs for other runs within a second.

        Not ``ray.cancel``: a cancel that meets the task's completion aborts the whole
        driver in Ray's core worker (``coordinator.stops`` says how, and what is done
        instead).
        """
        self._stops.stop(self._pending)
        self.slots.give(len(self._pending))
        self._pending.clear()
        self.discard_spare()

    def close(self) -> None:
        if self._owns_cluster:
            # Shutting the cluster down stops every task; cancelling them first would
            # only race their completion.
            self.slots.give(len(self._pending))
            self.slots.give_spare(len(self._spare))
            self._pending.clear()
            self._spare.clear()
            self._ray.shutdown()
            self._stops.forget()
        else:
            self.cancel()
