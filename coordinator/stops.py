"""Stopping a robot's task on the farm without ``ray.cancel``.

A coordinator drops tasks it no longer waits for: a run cancelled or stopped, a guess of
the next generation that was not the robot bred (``coordinator.speculation``), a guess
giving its CPU to another run's robot. ``ray.cancel`` races the task's completion in
Ray's core worker: when a task's reply arrives just as it is cancelled, the driver aborts
on a failed check (``task_manager.cc``: "Check failed: it != submissible_tasks_.end()
Tried to complete task that was not pending"), taking every run it drives with it. Seen
on a Slurm job stopping at its time limit, which then failed instead of requeueing.

So robofarm never cancels a task. It posts the task's id on a board instead: one Ray
actor per driver, on the driver's node, started with the dispatcher so that it is up
before anything is stopped. A task asks the board, at most every ``POLL_SECONDS``
and only between simulations, whether it was stopped, and ends there
(``worker.task.TaskStopped``); its result, if any, is never read. Every task asks once
as it starts (about a millisecond), so one stopped while it waited for a CPU ends there.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the board's worker imports this module: it must not load the physics
    from robofarm.worker.task import TaskRequest, TaskResult

POLL_SECONDS = 0.5
"""How often a task asks the board at most: two actor calls of about a millisecond a
second, and a stopped task frees its CPU within that (or one simulation, if longer)."""

ASK_TIMEOUT_SECONDS = 10.0
"""A board that does not answer within this counts as "not stopped": a question about
an unwanted result must never fail, or hold up, a robot that is wanted."""


class StopBoard:
    """The ids of the tasks a driver stopped, until each has been told (the actor)."""

    def __init__(self) -> None:
        self._stopped: set[str] = set()

    def stop(self, task_ids: list[str]) -> None:
        self._stopped.update(task_ids)

    def take(self, task_id: str) -> bool:
        """Whether ``task_id`` was stopped; a task asks until told, so it is forgotten then."""
        if task_id in self._stopped:
            self._stopped.discard(task_id)
            return True
        return False


def board_name(job_id: str) -> str:
    """One board per driver (Ray job): its tasks, in the driver's namespace, find it."""
    return f"robofarm-stops-{job_id}"


class Stops:
    """The driver's side: stop tasks by their object refs (shared by a process's runs)."""

    def __init__(self, ray: Any) -> None:
        self._ray = ray
        self._board: Any = None

    def stop(self, refs: Iterable[Any]) -> None:
        """Tell the tasks of ``refs`` to stop; returns at once (nothing is waited for)."""
        ids = [ref.task_id().hex() for ref in refs]
        if ids:
            self.start().stop.remote(ids)

    def start(self) -> Any:
        """The board, started if it is not yet (its worker process takes seconds to start,
        so the dispatcher starts it before any task); returns at once."""
        if self._board is None:
            from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

            context = self._ray.get_runtime_context()
            # On the driver's own node: a worker node that dies must not take it along.
            here = NodeAffinitySchedulingStrategy(node_id=context.get_node_id(), soft=False)
            actor = self._ray.remote(num_cpus=0, max_restarts=0)(StopBoard)
            self._board = actor.options(
                name=board_name(context.get_job_id()), get_if_exists=True, scheduling_strategy=here
            ).remote()
        return self._board

    def forget(self) -> None:
        """The cluster was shut down: the board went with it."""
        self._board = None


class _Asked:
    """A task's ``should_stop``: asks its driver's board, at most every ``POLL_SECONDS``."""

    def __init__(self, ray: Any) -> None:
        self._ray = ray
        context = ray.get_runtime_context()
        self._task_id = context.get_task_id()
        self._name = board_name(context.get_job_id())
        self._board: Any = None
        self._due = 0.0  # asked first as the task starts: one stopped while queued ends there

    def __call__(self) -> bool:
        now = time.monotonic()
        if now < self._due:
            return False
        self._due = now + POLL_SECONDS
        ray = self._ray
        if self._board is None:
            try:
                self._board = ray.get_actor(self._name)
            except ValueError:  # not started yet
                return False
        try:
            return bool(
                ray.get(self._board.take.remote(self._task_id), timeout=ASK_TIMEOUT_SECONDS)
            )
        except (ray.exceptions.RayActorError, ray.exceptions.GetTimeoutError):
            self._board = None  # looked up again next time
            return False


def run_farm_task(request: TaskRequest) -> TaskResult | None:
    """``run_task`` as a Ray task: None once its driver stopped it (nobody reads that)."""
    import ray

    from robofarm.worker.task import TaskStopped, run_task

    try:
        return run_task(request, should_stop=_Asked(ray))
    except TaskStopped:
        return None
