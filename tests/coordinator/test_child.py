"""The child-process dispatcher of ``robofarm serve --local``: the same robots as in
process, a stop that kills the child at once, a dying child costing one robot."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np

from robofarm import robot
from robofarm.coordinator.child import ChildProcessDispatcher
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.worker.task import TaskRequest
from tests.coordinator.run_helpers import dumped_run

GENOME = robot.dumps(robot.random_genome(np.random.default_rng(5)))


def _request(robot_id: int, *, duration: float = 0.5) -> TaskRequest:
    return TaskRequest(
        robot_id=robot_id,
        genome=GENOME,
        physics="fast",
        duration=duration,
        learning_budget=2,
        seed=robot_id,
    )


def test_a_run_evaluated_in_a_child_process_is_the_run_evaluated_in_process(tmp_path) -> None:  # type: ignore[no-untyped-def]
    child = ChildProcessDispatcher()
    try:
        ours = dumped_run(f"sqlite:///{tmp_path / 'child.sqlite'}", child, seed=3)
        pid = child._process.pid if child._process is not None else None
    finally:
        child.close()
    assert pid is not None and pid != os.getpid()
    assert ours == dumped_run(f"sqlite:///{tmp_path / 'local.sqlite'}", LocalDispatcher(), seed=3)


def test_a_stop_kills_the_child_and_leaves_the_robot_unevaluated() -> None:
    child = ChildProcessDispatcher()
    stop = threading.Event()
    try:
        results = child.run([_request(1, duration=120.0), _request(2)], stop=stop)
        timer = threading.Timer(3.0, stop.set)
        timer.start()
        started = time.perf_counter()
        assert list(results) == []  # neither robot: the first was cut short
        assert time.perf_counter() - started < 10.0  # not the 120 s the robot would take
        assert child._process is None
    finally:
        child.close()


def test_a_child_that_dies_fails_its_robot_and_the_next_robot_gets_a_new_child() -> None:
    child = ChildProcessDispatcher()
    try:
        first = next(iter(child.run([_request(1)])))
        assert first.error is None
        killed = child._process
        assert killed is not None and killed.pid is not None
        results = child.run([_request(2, duration=120.0), _request(3)])
        threading.Timer(2.0, os.kill, (killed.pid, signal.SIGKILL)).start()
        died, after = list(results)
        assert died.robot_id == 2 and died.error is not None and "died" in died.error
        assert after.robot_id == 3 and after.error is None
        assert child._process is not None and child._process.pid != killed.pid
    finally:
        child.close()
