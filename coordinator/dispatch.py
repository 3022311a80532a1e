"""Getting robots evaluated: in this process, or as Ray tasks on a farm.

Both dispatchers yield results as they complete, in whatever order; the coordinator records
each one the moment it arrives, and determinism never depends on that order.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from robofarm.coordinator.errors import FarmError
from robofarm.coordinator.rayenv import apply_cluster_env
from robofarm.worker.task import TaskRequest, TaskResult, failed_result, run_task


class Dispatcher(Protocol):
    """Yields results as they complete; stops early, dropping the rest, once ``stop`` is set."""

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]: ...

    def close(self) -> None: ...


class LocalDispatcher:
    """Evaluates in the calling process, one robot after another (tests, benchmarks)."""

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for request in requests:
            if stop is not None and stop.is_set():
                return
            yield run_task(request)

    def close(self) -> None:
        return None


# One thread per task: a task is one CPU, and BLAS/OpenMP pools would fight over it.
SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


class CpuSlots:
    """The farm's CPUs as one budget of tasks in flight, shared by the dispatchers of every
    run a process drives at once.

    A run at its generational barrier holds only its last few tasks; with a shared budget
    the CPUs it frees go to the other runs' queues at once, and the farm never holds more
    tasks than CPUs (a task beyond that would queue on the driver's node, see
    ``RayDispatcher``). ``capacity`` is asked again at every ``take``, so nodes that join
    or leave change the budget.
    """

    def __init__(self, *, capacity: Callable[[], int]) -> None:
        self._capacity = capacity
        self._used = 0
        self._changed = threading.Condition()

    def take(self, wanted: int) -> int:
        """Up to ``wanted`` slots, as many as are free now (maybe 0)."""
        if wanted <= 0:
            return 0
        with self._changed:
            free = max(0, self._capacity() - self._used)
            granted = min(wanted, free)
            self._used += granted
            return granted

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


def _restore_sigterm(handler: object) -> None:
    """Put back a SIGTERM handler the caller had installed (``robofarm.stopping``'s, a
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
            runtime_env = {"env_vars": SINGLE_THREAD_ENV}
            if address is None:
                # Embedded: a local Ray of this machine's (or num_cpus) CPUs, on loopback.
                ray.init(
                    runtime_env=runtime_env,
                    log_to_driver=False,
                    configure_logging=False,
                    include_dashboard=False,
                    num_cpus=num_cpus,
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
        self._remote = ray.remote(num_cpus=1, max_retries=max_retries)(run_task)
        self._in_flight_per_cpu = in_flight_per_cpu
        self._shared = slots is not None
        # Shared: look for results more often, so a slot another run frees is used soon.
        self._wait_timeout = min(wait_timeout, 0.2) if self._shared else wait_timeout
        self.slots = slots if slots is not None else CpuSlots(capacity=self.capacity)
        self._pending: dict[Any, TaskRequest] = {}

    def sibling(self) -> RayDispatcher:
        """A dispatcher for another run on the same cluster, sharing this one's CPU budget.
        It does not own the cluster: closing it cancels only its own tasks."""
        return RayDispatcher(
            max_retries=self._max_retries,
            in_flight_per_cpu=self._in_flight_per_cpu,
            slots=self.slots,
        )

    def capacity(self) -> int:
        """Tasks the cluster can run at once: its CPUs times ``in_flight_per_cpu``."""
        cpus = int(self._ray.cluster_resources().get("CPU", 1))
        return max(1, cpus * self._in_flight_per_cpu)

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        ray = self._ray
        queue = list(reversed(requests))
        while queue or self._pending:
            if stop is not None and stop.is_set():
                self.cancel()  # a cancelled run frees the farm's CPUs at once
                return
            for _ in range(self.slots.take(len(queue))):
                request = queue.pop()
                self._pending[self._remote.remote(request)] = request
            if not self._pending:
                self.slots.wait(self._wait_timeout)  # every CPU busy with other runs' tasks
                continue
            ready, _ = ray.wait(list(self._pending), num_returns=1, timeout=self._wait_timeout)
            for ref in ready:
                request = self._pending.pop(ref)
                self.slots.give(1)
                try:
                    result: TaskResult = ray.get(ref)
                except ray.exceptions.RayTaskError as error:
                    result = failed_result(request, f"task raised: {error.cause!r}")
                except ray.exceptions.TaskCancelledError:
                    continue
                yield result

    def cancel(self) -> None:
        """Cancel the tasks in flight, freeing their CPUs for other runs.

        Not ``force=True``: force kills the task's worker process, and when a task
        completes just as that happens Ray's core worker aborts the whole driver
        (``task_manager.cc``: "Check failed: it != submissible_tasks_.end() Tried to
        retry task that was not pending", ray-project/ray#54798): the dead worker makes
        it retry a task the cancel has already ended. A plain cancel interrupts the task
        in its worker (``KeyboardInterrupt`` at its next Python step, the simulation
        loop's), which dies with nothing to retry.
        """
        for ref in list(self._pending):
            self._ray.cancel(ref, force=False)
        self.slots.give(len(self._pending))
        self._pending.clear()

    def close(self) -> None:
        if self._owns_cluster:
            # Shutting the cluster down stops every task; cancelling them first would
            # only race their completion.
            self.slots.give(len(self._pending))
            self._pending.clear()
            self._ray.shutdown()
        else:
            self.cancel()
