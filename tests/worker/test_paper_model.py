"""The ``paper`` model: the facts ``../shared/reference/paper-model`` reports for the paper's
own pipeline, rebuilt programmatically and checked here on small robots (the 40-robot
comparison against the reference is ``robofarm bench model``, docs/fidelity.md)."""

import hashlib

import mujoco
import numpy as np
import pytest

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, Hinge
from robofarm.worker import geometry as geo
from robofarm.worker.fitness import count_outliers, paper_score
from robofarm.worker.model import compile_robot, mjcf
from robofarm.worker.perlin import pnoise2
from robofarm.worker.presets import FAST, PAPER
from robofarm.worker.schedule import paper_schedule
from robofarm.worker.simulation import control_table, simulator_for
from robofarm.worker.terrain import paper_terrain


def _compiled(genome: Genome, preset=PAPER):  # type: ignore[no-untyped-def]
    return compile_robot(robot.develop(genome), preset)


def test_root_body_mass_comes_from_box_volume_at_1000_kg_m3() -> None:
    genome = Genome(core=Core(front=Brick(front=Hinge(front=Brick())), back=Hinge()))
    model = _compiled(genome).model
    frame = np.prod(geo.PAPER_LAYOUT.frame_size)
    root = 1000.0 * (geo.CORE_SIZE**3 + geo.BRICK_SIZE**3 + 2 * frame)
    assert model.body_mass[model.body("core").id] == pytest.approx(root, rel=1e-12)
    # the servo sides keep the nominal masses: servo boxes, plus the brick beyond one
    servo = geo.SERVO1_MASS + geo.SERVO2_MASS
    masses = sorted(model.body_mass[model.body("core").id + 1 :].tolist())
    assert masses == pytest.approx([servo, servo + geo.BRICK_MASS])


def test_hinge_joint_and_child_face_sit_where_the_papers_builder_puts_them() -> None:
    genome = Genome(core=Core(front=Hinge(front=Hinge())))
    compiled = _compiled(genome)
    data = mujoco.MjData(compiled.model)
    data.qpos[:] = compiled.start_qpos
    mujoco.mj_kinematics(compiled.model, data)
    core = data.xpos[compiled.model.body("core").id]
    anchors = sorted(data.xanchor[j][0] - core[0] for j in range(1, compiled.model.njnt))
    face = geo.CORE_ATTACH
    np.testing.assert_allclose(anchors, [face + 0.034525, face + 0.083675 + 0.034525], atol=1e-12)
    assert compiled.model.jnt_range[1].tolist() == [-1.0472, 1.0472]


def test_self_collision_is_on_between_robot_boxes() -> None:
    model = _compiled(Genome(core=Core(front=Hinge(front=Brick()), back=Brick()))).model
    boxes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    assert all(model.geom_contype[g] == 1 and model.geom_conaffinity[g] == 1 for g in boxes)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT == 0


def test_terrain_is_the_papers_height_field() -> None:
    # values of the paper's hfield_data (paper-model --hfield), row 0 and the walls
    field = paper_terrain("rough")
    # paper-model's terrain.data_sha256_float32: the paper's hfield_data, every point
    digest = hashlib.sha256(field.elevation.astype(np.float32).tobytes()).hexdigest()
    assert digest == "bd524ead5693502281b2a7a042ec38ebfa4e11fad1eb9bfde76c058f533c75fc"
    np.testing.assert_allclose(
        field.elevation[0, :5], [0.0, -0.02999003, -0.05989938, 0.18198866, -0.16631895], atol=1e-8
    )
    assert np.all(field.elevation[:, 35] == 2.0) and np.all(field.elevation[:, 65] == 2.0)
    assert np.all(field.elevation[91:, 36:65] == 0.0)  # the flat tenth, under the start
    assert field.elevation.shape == (100, 100) and field.size == (10.0, 10.0, 0.3, 0.1)
    corridor = field.heights[:91, 36:65]
    assert corridor.std() == pytest.approx(0.0417, abs=5e-4)


def test_pnoise2_matches_the_noise_package() -> None:
    # noise.pnoise2 1.2.2 values (computed with the package in the reference venv)
    assert pnoise2(1.3, 2.7, 10) == pytest.approx(0.06637373566627502, abs=0)
    assert pnoise2(1.3, 2.7, 1) == pytest.approx(0.15553656220436096, abs=0)
    assert pnoise2(30.0, 30.0, 10) == 0.0  # zero on the lattice in every octave
    with pytest.raises(ValueError, match="octaves"):
        pnoise2(0.0, 0.0, 0)


def test_the_robot_starts_at_the_origin_dropped_from_a_tenth_above_z0() -> None:
    genome = robot.random_genome(np.random.default_rng(2))
    compiled = _compiled(genome)
    model, data = compiled.model, mujoco.MjData(compiled.model)
    data.qpos[:] = compiled.start_qpos
    mujoco.mj_kinematics(model, data)
    lows = [
        data.geom_xpos[g][2] - (np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g])[2]
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    ]
    assert min(lows) == pytest.approx(0.1, abs=1e-12)
    assert compiled.start_qpos[:2].tolist() == [0.0, 0.0]


def test_control_starts_at_50_ms_and_follows_the_papers_loop() -> None:
    schedule = paper_schedule(0.001, 30.0, 20.0)
    assert schedule.steps == 30000 and schedule.control[0] == 50 and len(schedule.control) == 599
    gaps = set(np.diff(schedule.control).tolist())
    assert gaps == {49, 50, 51}  # floor(time / 0.05) lands a step early or late now and then
    assert len(schedule.sample) + 2 == 151  # 5 Hz samples, the first and the last state too
    genome = Genome(core=Core(front=Hinge()))
    sim = simulator_for(robot.develop(genome), PAPER.with_duration(1.0))
    table = control_table(sim.robot, np.array([0.5, 0.25]), sim.preset)
    clock = np.arange(table.shape[0]) * 0.2
    np.testing.assert_allclose(table[:, 0], 0.5 * np.sin(clock + np.pi / 2), atol=1e-12)


def test_outlier_rule_counts_step_lengths_beyond_2_5_iqr() -> None:
    # steps of 1, 2, 3, 1, 2, 3, ... / 64 m along x: Q1 1/64, Q3 3/64, bounds -4/64 and 8/64
    steps = np.array([(1 + k % 3) / 64 for k in range(30)])
    steady = np.column_stack([np.cumsum(steps), np.zeros(30)])
    assert count_outliers(steady) == 0
    jumpy = steady.copy()
    jumpy[10:] += [9 / 64, 0.0]  # one step of 10/64 or more: an outlier
    assert count_outliers(jumpy) == 1
    jumpy[20:] += [0.0, 9 / 64]
    assert count_outliers(jumpy) == 2
    assert paper_score(jumpy, 1.2, 0.0) == paper_score(jumpy, 1.2, -5.0)  # outliers come first
    assert paper_score(jumpy, 1.2, 0.0).zeroed_by == "outliers"
    assert paper_score(steady, 0.19, -1.5).zeroed_by == "fall"
    kept = paper_score(steady, 0.19, 0.0)
    assert (kept.fitness, kept.zeroed_by, kept.outliers) == (0.19, None, 0)


def test_fitness_applies_the_papers_rules_to_the_displacement() -> None:
    genome = robot.random_genome(np.random.default_rng(3))
    sim = simulator_for(robot.develop(genome), FAST.with_duration(3.0))
    result = sim.evaluate(robot.parameters(genome))
    assert result.simulated and not result.unstable
    assert result.fitness == (0.0 if result.zeroed_by else result.displacement)


def test_flat_terrain_is_the_papers_strip() -> None:
    field = paper_terrain("flat")
    assert field.size == (3.0, 20.0, 1.0, 0.1) and not field.elevation.any()
    genome = Genome(core=Core(front=Hinge(), back=Hinge()))
    model = compile_robot(robot.develop(genome), PAPER.with_terrain("flat")).model
    np.testing.assert_allclose(model.geom("ground").pos, [19.0, 0.0, 0.0])


def test_mjcf_keeps_the_papers_surface_with_normalised_data() -> None:
    genome = Genome(core=Core(front=Hinge(), sides=Brick()))
    loaded = mujoco.MjModel.from_xml_string(mjcf(robot.develop(genome), PAPER))
    field = paper_terrain("rough")
    heights = loaded.hfield_data * loaded.hfield_size[0, 2] + loaded.geom("ground").pos[2]
    np.testing.assert_allclose(heights, field.heights.ravel(), atol=1e-6)


def test_step_controls_replay_the_evaluation_in_mujoco_rollout() -> None:
    from mujoco import rollout

    genome = Genome(core=Core(front=Hinge(front=Brick()), sides=Hinge()))
    sim = simulator_for(robot.develop(genome), FAST.with_duration(1.0))
    params = robot.parameters(genome)
    controls = sim.step_controls(params)
    assert not controls[: sim.schedule.control[0]].any()  # ctrl 0 until the first call
    result = sim.evaluate(params)
    model, data = sim.robot.model, mujoco.MjData(sim.robot.model)
    data.qpos[:] = sim.robot.start_qpos
    mujoco.mj_forward(model, data)
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    states, _ = rollout.rollout(model, data, state[None], controls[None])
    qpos_end = states[0, -1, 1 : 1 + model.nq]  # FULLPHYSICS starts with time, then qpos
    np.testing.assert_array_equal(qpos_end, sim.data.qpos)
    # the paper's displacement is read from xpos, a step behind qpos
    assert result.displacement == sim.data.xpos[sim.robot.core_body][0] - sim.robot.start_qpos[0]
    assert abs(result.displacement - (qpos_end[0] - sim.robot.start_qpos[0])) < 1e-3
