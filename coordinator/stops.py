"""Stopping a robot's task on the farm without ``ray.cancel``.

A coordinator drops tasks it no longer waits for: a run cancelled or stopped, a guess of
the next generation that was not the robot bred (``coordinator.speculation``), a guess
giving its CPU to another run's robot. ``ray.cancel`` races the task's completion in
Ray's core worker: when a task's reply arrives just as it is cancelled, the driver aborts
on a failed check (``task_manager.cc``: "Check failed: it != submissible_tasks_.end()
Tried to complete task that was not pending"), taking every run it drives with it. Seen
on a Slurm job stopping at its time limit, which then failed instead of requeueing.

So robofarm never cancels a task. It posts the task's id on a board instead, one Ray
actor per driver, made the first time something is stopped; a task asks the board, at
most once a second and only between simulations, whether it was stopped, and ends there
(``worker.task.TaskStopped``). Its result, if any, is never read. A task shorter than a
second never asks; a longer one of a driver that never stopped anything finds no board
and goes on, at the cost of one lookup a second.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from robofarm.worker.task import TaskRequest, TaskResult, TaskStopped, run_task

POLL_SECONDS = 1.0
"""How often a task asks the board at most: its cost stays one actor call a second,
and a stopped task frees its CPU within that (or one simulation, if longer)."""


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
        if not ids:
            return
        if self._board is None:
            name = board_name(self._ray.get_runtime_context().get_job_id())
            actor = self._ray.remote(num_cpus=0, max_restarts=0)(StopBoard)
            self._board = actor.options(name=name, get_if_exists=True).remote()
        self._board.stop.remote(ids)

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
        self._due = time.monotonic() + POLL_SECONDS  # a task shorter than that never asks

    def __call__(self) -> bool:
        now = time.monotonic()
        if now < self._due:
            return False
        self._due = now + POLL_SECONDS
        if self._board is None:
            try:
                self._board = self._ray.get_actor(self._name)
            except ValueError:  # the driver has stopped nothing yet
                return False
        return bool(self._ray.get(self._board.take.remote(self._task_id)))


def run_farm_task(request: TaskRequest) -> TaskResult | None:
    """``run_task`` as a Ray task: None once its driver stopped it (nobody reads that)."""
    import ray

    try:
        return run_task(request, should_stop=_Asked(ray))
    except TaskStopped:
        return None
