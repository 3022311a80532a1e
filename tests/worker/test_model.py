"""The v1 model (robofarm's first, kept for runs recorded with it), built with MjSpec.

The paper's model is tested in ``test_paper_model.py``."""

import mujoco
import numpy as np
import pytest

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, Hinge
from robofarm.worker import geometry as geo
from robofarm.worker.model import build_spec, compile_robot, mjcf
from robofarm.worker.presets import FAST_V1 as FAST
from robofarm.worker.presets import PAPER_V1 as PAPER
from robofarm.worker.terrain import TerrainSettings, make_terrain

HINGE_MASS = geo.HINGE_FRAME_MASS + geo.SERVO1_MASS + geo.SERVO2_MASS


def _robot_mass(model: mujoco.MjModel) -> float:
    return float(sum(model.body_mass[model.body("core").id :]))


def test_masses_add_up_to_the_modules() -> None:
    genome = Genome(core=Core(front=Brick(front=Hinge()), sides=Hinge(front=Brick())))
    model = compile_robot(robot.develop(genome), PAPER).model
    expected = geo.CORE_MASS + 3 * geo.BRICK_MASS + 3 * HINGE_MASS
    assert _robot_mass(model) == pytest.approx(expected, rel=1e-9)


def test_one_body_per_hinge_and_bricks_fused() -> None:
    genome = Genome(core=Core(front=Brick(front=Brick(front=Hinge(front=Brick()))), back=Hinge()))
    model = compile_robot(robot.develop(genome), PAPER).model
    # world, core, two servo bodies
    assert model.nbody == 4
    assert model.njnt == 3  # free joint + 2 hinges
    assert model.ngeom == 1 + 1 + 3 + 2 * 3  # ground, core, bricks, hinge parts


def test_hinge_joint_range_armature_and_pd_servo() -> None:
    genome = Genome(core=Core(front=Hinge(amplitude=0.3, phase=0.1)))
    model = compile_robot(robot.develop(genome), PAPER).model
    joint = model.joint("hinge1")
    assert joint.type == mujoco.mjtJoint.mjJNT_HINGE
    np.testing.assert_allclose(joint.range, [-1.047197551, 1.047197551])
    assert joint.armature == pytest.approx(0.02)
    assert model.nu == 1
    # position servo kp 5 with a velocity term kv 0.05 toward target velocity 0
    np.testing.assert_allclose(model.actuator_gainprm[0, :1], [5.0])
    np.testing.assert_allclose(model.actuator_biasprm[0, :3], [0.0, -5.0, -0.05])
    np.testing.assert_allclose(model.actuator_ctrlrange[0], [-1.047197551, 1.047197551])


def test_hinge_rotates_about_the_slots_local_y_axis() -> None:
    # A hinge on the core's front with rotation 0 turns about world y; rotated 90 about x.
    for rotation, axis in ((0, [0, 1, 0]), (90, [0, 0, 1])):
        genome = Genome(core=Core(front=Hinge(rotation=rotation)))
        model = compile_robot(robot.develop(genome), PAPER).model
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        np.testing.assert_allclose(np.abs(data.xaxis[model.joint("hinge1").id]), axis, atol=1e-9)


def test_children_attach_at_the_faces() -> None:
    genome = Genome(core=Core(front=Brick(front=Brick())))
    model = compile_robot(robot.develop(genome), PAPER).model
    first = model.geom("brick1").pos
    second = model.geom("brick2").pos
    np.testing.assert_allclose(first, [geo.CORE_ATTACH + geo.BRICK_SIZE / 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(second - first, [geo.BRICK_SIZE, 0, 0], atol=1e-12)


def test_mirror_copy_lands_on_the_right_side() -> None:
    genome = Genome(core=Core(sides=Brick(front=Brick())))
    model = compile_robot(robot.develop(genome), PAPER).model
    left = [model.geom(f"brick{i}").pos for i in (1, 2)]
    right = [model.geom(f"brick{i}").pos for i in (3, 4)]
    for l_pos, r_pos in zip(left, right, strict=True):
        np.testing.assert_allclose(r_pos, l_pos * [1, -1, 1], atol=1e-12)


def test_opposite_phase_offsets_only_mirror_copies() -> None:
    genome = Genome(core=Core(front=Hinge(), sides=Hinge()), mirror_phase="opposite")
    compiled = compile_robot(robot.develop(genome), PAPER)
    assert compiled.hinge_param.tolist() == [0, 1, 1]
    np.testing.assert_allclose(compiled.phase_offset, [0.0, 0.0, np.pi])
    same = compile_robot(robot.develop(Genome(core=genome.core)), PAPER)
    np.testing.assert_allclose(same.phase_offset, [0.0, 0.0, 0.0])


def test_robot_starts_with_its_lowest_point_a_tenth_above_the_ground() -> None:
    genome = robot.random_genome(np.random.default_rng(5))
    compiled = compile_robot(robot.develop(genome), PAPER)
    model, data = compiled.model, mujoco.MjData(compiled.model)
    data.qpos[:] = compiled.start_qpos
    mujoco.mj_kinematics(model, data)
    lows, xs, ys = [], [], []
    for g in range(1, model.ngeom):
        reach = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]
        lows.append(data.geom_xpos[g][2] - reach[2])
        xs.append(data.geom_xpos[g][0])
        ys.append(data.geom_xpos[g][1])
    terrain = make_terrain(TerrainSettings())
    ground = terrain.max_height_in(min(xs), max(xs), min(ys), max(ys))
    assert min(lows) == pytest.approx(ground + 0.1, abs=1e-9)
    assert compiled.start_qpos[0] == pytest.approx(-9.0)


def test_robot_geoms_touch_only_the_ground() -> None:
    genome = robot.random_genome(np.random.default_rng(2))
    spec, _, _ = build_spec(robot.develop(genome), PAPER)
    model = spec.compile()
    ground = model.geom("ground").id
    for g in range(model.ngeom):
        if g == ground:
            continue
        with_ground = (model.geom_contype[g] & model.geom_conaffinity[ground]) or (
            model.geom_contype[ground] & model.geom_conaffinity[g]
        )
        with_self = model.geom_contype[g] & model.geom_conaffinity[g]
        assert with_ground and not with_self


def test_presets_set_the_integrator_and_timestep() -> None:
    genome = Genome(core=Core(front=Hinge()))
    paper = compile_robot(robot.develop(genome), PAPER).model
    fast = compile_robot(robot.develop(genome), FAST).model
    assert paper.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert paper.opt.timestep == 0.001
    assert fast.opt.timestep == FAST.timestep


def test_mjcf_text_loads_in_mujoco_with_the_same_structure() -> None:
    genome = robot.random_genome(np.random.default_rng(4))
    text = mjcf(robot.develop(genome), PAPER)
    loaded = mujoco.MjModel.from_xml_string(text)
    original = compile_robot(robot.develop(genome), PAPER).model
    assert (loaded.nbody, loaded.njnt, loaded.ngeom, loaded.nu) == (
        original.nbody,
        original.njnt,
        original.ngeom,
        original.nu,
    )
    np.testing.assert_allclose(loaded.body_mass, original.body_mass, rtol=1e-5)
    np.testing.assert_allclose(loaded.hfield_data, original.hfield_data, atol=1e-5)
    assert "<hfield" in text and 'integrator="RK4"' in text


def test_terrain_is_fixed_with_a_corridor_and_flat_end() -> None:
    terrain = make_terrain(TerrainSettings())
    again = make_terrain(TerrainSettings(seed=0, octaves=10))
    np.testing.assert_array_equal(terrain.heights, again.heights)
    h = terrain.heights
    walls = [r for r in range(h.shape[0]) if np.all(h[r] == 0.6)]
    assert len(walls) == 2
    step = 20.0 / 99
    assert (walls[1] - walls[0]) * step == pytest.approx(6.0, abs=step)
    assert np.ptp(h[walls[0] + 1 : walls[1], 90:]) == 0.0  # the last tenth is flat
    assert 0.05 < h[walls[0] + 1 : walls[1], :90].std() < 0.2  # and the rest is rough
    other = make_terrain(TerrainSettings(seed=1))
    assert not np.array_equal(other.heights, terrain.heights)
