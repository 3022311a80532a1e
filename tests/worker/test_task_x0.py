"""A task given explicit starting parameters (a post-hoc job's robot): its first sample is
those parameters, evaluated, and a vector that does not fit the genome fails the robot."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from robofarm import robot
from robofarm.worker.presets import FAST
from robofarm.worker.simulation import evaluate_genome
from robofarm.worker.task import TaskRequest, run_task

SHORT = 1.0


def _genome() -> robot.Genome:
    rng = np.random.default_rng(4)
    while True:
        genome = robot.random_genome(rng)
        if robot.develop(genome).hinge_count > 0:
            return genome


def _request(genome: robot.Genome, x0: tuple[float, ...] | None) -> TaskRequest:
    return TaskRequest(
        robot_id=0,
        genome=robot.dumps(genome),
        physics="fast",
        duration=SHORT,
        learning_budget=2,
        seed=1,
        x0=x0,
    )


def test_first_sample_is_x0_evaluated() -> None:
    genome = _genome()
    n = len(robot.parameters(genome))
    x0 = tuple(float(v) for v in np.linspace(0.1, 0.9, n))
    result = run_task(_request(genome, x0))
    plain = evaluate_genome(robot.with_parameters(genome, x0), FAST.with_duration(SHORT))
    assert not result.failed
    assert result.samples[0] == (x0, plain.fitness)
    assert result.samples[0][0] != robot.parameters(genome)


def test_no_x0_keeps_the_genome_own_parameters() -> None:
    genome = _genome()
    result = run_task(_request(genome, None))
    assert result.samples[0][0] == robot.parameters(genome)


def test_x0_of_the_wrong_length_fails_the_robot() -> None:
    genome = _genome()
    result = run_task(replace(_request(genome, None), x0=(0.5,)))
    assert result.failed and result.error is not None and "params" in result.error
