"""Stopping tasks on a real local Ray cluster: no driver abort, and the CPU back soon."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from robofarm import robot
from robofarm.coordinator.dispatch import RayDispatcher
from robofarm.coordinator.stops import StopBoard
from robofarm.worker.task import TaskRequest, TaskResult
from tests.coordinator.stop_storm import HINGELESS

ROOT = Path(__file__).resolve().parents[2]


def test_a_board_tells_each_stopped_task_once() -> None:
    board = StopBoard()
    board.stop(["a", "b"])
    assert [board.take("a"), board.take("a"), board.take("b"), board.take("c")] == [
        True,
        False,
        True,
        False,
    ]


@pytest.mark.ray
@pytest.mark.slow
def test_stopping_tasks_just_as_they_complete_never_aborts_the_driver() -> None:
    # With ray.cancel in place of the board this aborted the driver within seconds
    # ("Check failed: it != submissible_tasks_.end() Tried to complete task that was not
    # pending"), the way a Slurm job stopping at its time limit once failed.
    done = subprocess.run(
        [sys.executable, "-m", "tests.coordinator.stop_storm", "30"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Check failed" not in done.stderr
    stopped = int(done.stdout.split()[-2])
    assert stopped > 1000, done.stdout


def _long_task() -> TaskRequest:
    """Minutes of learning: 400 samples, the GP refitted on every one."""
    genome = next(
        g
        for g in (robot.random_genome(np.random.default_rng(s)) for s in range(50))
        if robot.parameters(g)
    )
    return TaskRequest(
        robot_id=1,
        genome=robot.dumps(genome),
        physics="fast",
        duration=1.0,
        learning_budget=400,
        seed=1,
    )


@pytest.mark.ray
@pytest.mark.slow
def test_a_stopped_task_gives_its_cpu_to_the_next_robot_within_seconds() -> None:
    import ray

    dispatcher = RayDispatcher(num_cpus=1)
    try:
        stop = threading.Event()
        first: list[TaskResult] = []
        runner = threading.Thread(
            target=lambda: first.extend(dispatcher.run([_long_task()], stop=stop))
        )
        runner.start()
        deadline = time.monotonic() + 60
        while ray.available_resources().get("CPU", 0.0) > 0.0:  # the long task holds it
            assert time.monotonic() < deadline, "the long task never started"
            time.sleep(0.05)
        time.sleep(3.0)  # well into its learning
        stop.set()
        runner.join(timeout=30)
        assert not runner.is_alive() and first == []
        stopped = time.monotonic()
        short = TaskRequest(
            robot_id=2,
            genome=HINGELESS,
            physics="fast",
            duration=0.5,
            learning_budget=1,
            seed=2,
        )
        results = list(dispatcher.run([short]))  # needs the one CPU the long task holds
        assert [r.robot_id for r in results] == [2]
        assert time.monotonic() - stopped < 15  # a poll every half second, then one simulation
    finally:
        dispatcher.close()
