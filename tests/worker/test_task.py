"""The farm's unit of work on real robots: learning against plain evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from robofarm import robot
from robofarm.worker.presets import FAST
from robofarm.worker.simulation import evaluate_genome
from robofarm.worker.task import TaskRequest, TaskStopped, run_task

SHORT = 2.0


def _request(genome: robot.Genome, *, budget: int, seed: int = 1) -> TaskRequest:
    return TaskRequest(
        robot_id=0,
        genome=robot.dumps(genome),
        physics="fast",
        duration=SHORT,
        learning_budget=budget,
        seed=seed,
    )


def _robot(seed: int) -> robot.Genome:
    return robot.random_genome(np.random.default_rng(seed))


def test_first_sample_is_a_plain_evaluation_of_the_genome() -> None:
    genome = _robot(4)
    result = run_task(_request(genome, budget=3))
    plain = evaluate_genome(genome, FAST.with_duration(SHORT)).fitness
    assert result.samples[0] == (robot.parameters(genome), plain)
    assert result.fitness == max(f for _, f in result.samples) >= plain
    assert result.evaluations == 3 and len(result.samples) == 3


def test_budget_one_is_a_single_evaluation() -> None:
    genome = _robot(4)
    result = run_task(_request(genome, budget=1))
    assert len(result.samples) == 1 and result.learned_params == robot.parameters(genome)
    assert type(result.fitness) is float


def test_same_seed_same_samples_different_seed_differs() -> None:
    genome = _robot(6)
    a = run_task(_request(genome, budget=4, seed=7))
    b = run_task(_request(genome, budget=4, seed=7))
    c = run_task(_request(genome, budget=4, seed=8))
    assert a.samples == b.samples
    assert a.samples[0] == c.samples[0] and a.samples[1:] != c.samples[1:]


@pytest.mark.slow
def test_learning_beats_the_inherited_parameters_on_most_robots() -> None:
    """12 random robots, 12 BO samples of 2 s each; measured here: 11 of 12 improved."""
    improved = 0
    for seed in range(12):
        result = run_task(_request(_robot(100 + seed), budget=12, seed=seed))
        if result.fitness > result.samples[0][1] + 1e-6:
            improved += 1
    assert improved >= 9


def test_only_the_built_hinges_pairs_are_learned() -> None:
    # core.sides.right (and its mirror copy) would fill the cells of core.front.left/right
    genome = robot.Genome(
        core=robot.Core(
            front=robot.Brick(
                left=robot.Hinge(amplitude=0.9, phase=0.1),
                right=robot.Hinge(amplitude=0.2, phase=0.4),
            ),
            sides=robot.Brick(right=robot.Hinge(amplitude=0.3, phase=0.7)),
        )
    )
    body = robot.develop(genome)
    assert [u.path for u in body.unbuilt] == ["core.sides.right", "core.sides.right (mirror copy)"]
    result = run_task(_request(genome, budget=4))
    assert len(result.learned_params) == 6 and len(result.samples) == 4
    # the unbuilt hinge's pair is the genome's own in every sample; the others move
    assert all(params[4:] == (0.3, 0.7) for params, _ in result.samples)
    assert result.learned_params[4:] == (0.3, 0.7)
    assert len({params[:4] for params, _ in result.samples}) == 4
    assert len(result.sample_zeroed_by) == 4


def test_a_robot_without_hinges_gets_one_sample_per_evaluation_it_is_charged() -> None:
    """Not simulated (nothing moves), charged the whole budget as in the paper: one sample
    per evaluation, fitness 0, so the database's samples count what its budget counts."""
    bricks = robot.Core(front=robot.Brick(left=robot.Brick()), back=robot.Brick())
    genome = robot.Genome(core=bricks)
    assert robot.develop(genome).hinge_count == 0 and robot.parameters(genome) == ()
    result = run_task(_request(genome, budget=3))
    assert not result.failed and result.fitness == 0.0 and result.evaluations == 3
    assert result.samples == (((), 0.0),) * 3 and result.learned_params == ()
    assert result.sample_zeroed_by == (None,) * 3 and result.simulation_seconds == 0.0


def test_a_robot_whose_hinges_were_all_left_unbuilt_keeps_its_genome_parameters() -> None:
    # core.sides.right's hinge (and its mirror copy) would fill core.front's side cells
    genome = robot.Genome(
        core=robot.Core(
            front=robot.Brick(left=robot.Brick(), right=robot.Brick()),
            sides=robot.Brick(right=robot.Hinge(amplitude=0.3, phase=0.7)),
        )
    )
    assert robot.develop(genome).hinge_count == 0
    result = run_task(_request(genome, budget=2))
    assert result.evaluations == 2 and result.samples == (((0.3, 0.7), 0.0),) * 2
    # the learned controller replays on the genome, like any robot's
    assert robot.with_parameters(genome, result.learned_params) == genome


def test_a_task_asked_to_stop_ends_before_its_next_simulation() -> None:
    genome = next(g for g in map(_robot, range(50)) if robot.parameters(g))  # has hinges
    asked: list[int] = []

    def should_stop() -> bool:
        asked.append(len(asked))
        return len(asked) > 3  # the check before the task, then before samples 1, 2, 3

    with pytest.raises(TaskStopped, match="stopped after 2 samples"):
        run_task(_request(genome, budget=10), should_stop=should_stop)
    assert len(asked) == 4


def test_a_task_stopped_before_it_starts_simulates_nothing() -> None:
    with pytest.raises(TaskStopped, match="before it started"):
        run_task(_request(_robot(4), budget=3), should_stop=lambda: True)
