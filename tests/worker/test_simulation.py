"""Evaluation: fitness, determinism, the hinge-less shortcut and unstable runs."""

import subprocess
import sys

import numpy as np
import pytest

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, Hinge
from robofarm.worker.presets import FAST, PAPER, PAPER_V1, PhysicsPreset, get_preset
from robofarm.worker.simulation import control_table, evaluate_genome, simulator_for

SHORT = FAST.with_duration(2.0)


def _genome(seed: int = 1) -> Genome:
    return robot.random_genome(np.random.default_rng(seed))


def test_robot_without_hinges_scores_zero_without_simulating() -> None:
    result = evaluate_genome(Genome(core=Core(front=Brick(), sides=Brick())), PAPER)
    assert result.fitness == 0.0 and not result.simulated and not result.unstable


def test_same_robot_same_fitness_in_another_process() -> None:
    genome = _genome()
    here = evaluate_genome(genome, SHORT).fitness
    code = (
        "import robot, sys\n"
        "from robofarm.worker.presets import FAST\n"
        "from robofarm.worker.simulation import evaluate_genome\n"
        "g = robot.loads(sys.stdin.read())\n"
        "print(repr(evaluate_genome(g, FAST.with_duration(2.0)).fitness))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        input=robot.dumps(genome),
        capture_output=True,
        text=True,
        check=True,
    )
    assert float(out.stdout) == here
    assert here != 0.0


def test_simulator_reuse_gives_identical_results() -> None:
    genome = _genome(3)
    sim = simulator_for(robot.develop(genome), SHORT)
    params = robot.parameters(genome)
    first = sim.evaluate(params).fitness
    sim.evaluate(np.full(len(params), 0.9))
    assert sim.evaluate(params).fitness == first


def test_a_moving_robot_goes_somewhere_and_zero_amplitude_stays_put() -> None:
    genome = Genome(core=Core(front=Hinge(front=Brick()), back=Hinge(front=Brick())))
    sim = simulator_for(robot.develop(genome), FAST.with_duration(5.0))
    still = sim.evaluate([0.0, 0.0, 0.0, 0.0]).fitness
    moving = sim.evaluate([1.0, 0.0, 1.0, 0.5]).fitness
    assert abs(still) < 0.02  # only settling on the rough ground
    assert abs(moving - still) > 0.01


def test_fitness_is_forward_displacement_of_the_core() -> None:
    genome = _genome(2)
    sim = simulator_for(robot.develop(genome), SHORT)
    result = sim.evaluate(robot.parameters(genome))
    # the core's xpos, as the paper reads it (a step behind qpos)
    core = sim.robot.core_body
    assert result.displacement == sim.data.xpos[core][0] - sim.robot.start_qpos[0]
    assert result.fitness == (0.0 if result.zeroed_by else result.displacement)


def test_v1_control_table_is_the_clipped_sine_at_20_hz_from_zero() -> None:
    genome = Genome(core=Core(front=Hinge(), sides=Hinge()), mirror_phase="opposite")
    sim = simulator_for(robot.develop(genome), PAPER_V1)
    params = np.array([1.0, 0.25, 0.5, 0.0])
    table = control_table(sim.robot, params, PAPER_V1)
    assert table.shape == (600, 3)
    t = np.arange(600) / 20.0
    np.testing.assert_allclose(
        table[:, 0], np.clip(np.sin(4 * t + np.pi / 2), -1.0472, 1.0472), atol=1e-4
    )
    np.testing.assert_allclose(table[:, 1], 0.5 * np.sin(4 * t))
    np.testing.assert_allclose(table[:, 2], 0.5 * np.sin(4 * t + np.pi))


def test_unstable_simulation_scores_zero_with_a_flag() -> None:
    genome = _genome(1)
    sim = simulator_for(robot.develop(genome), SHORT)
    sim.robot.model.actuator_gainprm[:, 0] = 1e9  # absurdly stiff servos blow up
    sim.robot.model.actuator_biasprm[:, 1] = -1e9
    result = sim.evaluate(np.ones(sim.dimension))
    assert result.unstable and result.fitness == 0.0 and result.simulated


def test_wrong_parameter_count_is_refused() -> None:
    sim = simulator_for(robot.develop(_genome()), SHORT)
    with pytest.raises(ValueError, match="params: expected"):
        sim.evaluate([0.5])


def test_preset_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="timestep"):
        PhysicsPreset(name="x", timestep=0.004)  # 50 ms is not a whole number of 4 ms steps
    with pytest.raises(ValueError, match="integrator"):
        PhysicsPreset(name="x", integrator="Verlet")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="preset: must be one of"):
        get_preset("turbo")


@pytest.mark.slow
def test_paper_preset_full_30_seconds_is_stable_on_random_robots() -> None:
    for seed in range(3):
        result = evaluate_genome(_genome(seed), PAPER)
        assert result.simulated and not result.unstable
        assert abs(result.fitness) < 5.0
