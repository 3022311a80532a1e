"""Evaluating in one child process, one robot after another: ``robofarm serve --local``.

A server that drives a run with ``--local`` used to evaluate in a thread beside its
routes. The learner's Python (the posterior, the acquisition's L-BFGS-B) and the
simulation's bookkeeping hold the GIL, so every request queued behind them: under the
dashboard's load (``robofarm bench api``) the API answered 572 requests/s while its own
coordinator drove a run, against 899 with the run driven by a coordinator in another
process. In a child process the evaluation has a core to itself and the routes the other.

The child is spawned (not forked: the server has threads and open sockets), lazily at the
first robot, and kept for the next ones. It ignores SIGINT and SIGTERM, so a Ctrl-C in
the terminal or a stop sent to the process group reaches the server alone, which decides;
it exits when the server goes away (its end of
the pipe closes), so a killed server leaves nothing behind. A stop while a robot is being
evaluated kills the child at once (the robot stays pending, evaluated again on resume),
and a child that dies (a crash in native code) costs that robot alone: it is recorded as
failed with the reason and a new child takes the next one.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

from robofarm.coordinator.dispatch import TASK_ENV, one_at_a_time
from robofarm.worker.task import TaskRequest, TaskResult, failed_result, run_task

POLL_SECONDS = 0.2
"""How often a wait for the child's answer looks at the stop event and the child."""


def _serve_tasks(connection: Connection) -> None:
    """The child's loop: a request in, its result out, until the parent goes away."""
    # A terminal's Ctrl-C or a service manager's SIGTERM to the whole group is the
    # server's to handle: it kills this child when it stops (a robot cut short stays
    # pending), while a child dying by itself would record its robot as failed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    while True:
        try:
            request = connection.recv()
        except (EOFError, OSError):
            return
        connection.send(run_task(request))


class ChildProcessDispatcher:
    """``LocalDispatcher``'s one robot at a time, in a child process (module docstring)."""

    def __init__(self) -> None:
        self._context = multiprocessing.get_context("spawn")
        self._process: BaseProcess | None = None
        self._connection: Connection | None = None

    def _child(self) -> Connection:
        if self._connection is not None and self._process is not None and self._process.is_alive():
            return self._connection
        self._kill()
        ours, theirs = self._context.Pipe(duplex=True)
        saved = {name: os.environ.get(name) for name in TASK_ENV}
        # One CPU for the child, as for a Ray worker: BLAS pools of its own would take the
        # server's core too. Set here, the spawned interpreter inherits it.
        os.environ.update(TASK_ENV)
        try:
            process = self._context.Process(
                target=_serve_tasks, args=(theirs,), name="robofarm-evaluator", daemon=True
            )
            process.start()
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
        theirs.close()
        self._process, self._connection = process, ours
        return ours

    def _evaluate(self, request: TaskRequest, stop: threading.Event | None) -> TaskResult | None:
        """The request's result; None when ``stop`` was set first (the child is killed)."""
        connection = self._child()
        process = self._process
        try:
            connection.send(request)
            while not connection.poll(POLL_SECONDS):
                if stop is not None and stop.is_set():
                    self._kill()
                    return None
                if process is None or not process.is_alive():
                    raise EOFError
            result: TaskResult = connection.recv()
            return result
        except (EOFError, OSError):
            code = None if process is None else process.exitcode
            self._kill()
            return failed_result(
                request, f"the evaluating child process died (exit code {code}) on this robot"
            )

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        return one_at_a_time(requests, stop, lambda request: self._evaluate(request, stop))

    def sibling(self) -> ChildProcessDispatcher:
        """A dispatcher for another run driven at once: a child of its own."""
        return ChildProcessDispatcher()

    def _kill(self) -> None:
        if self._connection is not None:
            self._connection.close()
        if self._process is not None:
            if self._process.is_alive():
                self._process.kill()
            self._process.join(timeout=10)
        self._process = self._connection = None

    def close(self) -> None:
        self._kill()
