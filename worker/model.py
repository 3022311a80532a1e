"""A developed body becomes a MuJoCo model, built programmatically with MjSpec.

One MuJoCo body for the core and one per hinge's servo side; bricks and hinge brackets are
boxes fused into the body they hang from. Robot geoms collide with the ground only
(contype/conaffinity), as RoboGen bodies are built from a grid that already rules out
overlaps and self-contacts would only cost solver time. Each hinge carries one position
actuator with ``kv``: the kp 5 position servo plus the kv 0.05 velocity servo with target 0
of the paper's code, summed into one actuator since the two forces simply add.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from robot import Body
from worker import collision
from worker import geometry as geo
from worker.presets import HINGE_CONTACTS, PhysicsPreset
from worker.terrain import Terrain, TerrainSettings, make_terrain

FloatArray = npt.NDArray[np.float64]

_INTEGRATOR = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_CONE = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_COLOURS = {
    "core": (0.95, 0.8, 0.2, 1.0),
    "brick": (0.2, 0.45, 0.85, 1.0),
    "frame": (0.85, 0.3, 0.25, 1.0),
    "servo1": (0.85, 0.3, 0.25, 1.0),
    "servo2": (0.6, 0.2, 0.2, 1.0),
}
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
GROUND_CONTYPE, GROUND_CONAFFINITY = 1, 2
START_CLEARANCE = 0.1


@dataclass(frozen=True, slots=True)
class RobotModel:
    """A compiled robot on the terrain and what the controller needs to drive it.

    ``hinge_param`` maps each actuator to its genome parameter pair; ``phase_offset`` is 0
    or pi per actuator (pi for mirror copies when the genome's phases are opposite).
    """

    model: mujoco.MjModel
    hinge_param: npt.NDArray[np.int64]
    phase_offset: FloatArray
    start_qpos: FloatArray
    core_body: int


def _quat(matrix: FloatArray) -> FloatArray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(matrix, dtype=np.float64).ravel())
    return quat


def _module_frames(body: Body) -> tuple[list[FloatArray], list[FloatArray]]:
    """Each module's origin and rotation in the core's frame, at zero joint angles."""
    positions: list[FloatArray] = []
    rotations: list[FloatArray] = []
    for module in body.modules:
        rotation = module.matrix().astype(np.float64)
        if module.parent is None or module.slot is None:
            positions.append(np.zeros(3))
        else:
            parent = body.modules[module.parent]
            attach = np.array(geo.ATTACH_POINTS[parent.kind][module.slot])
            positions.append(positions[module.parent] + rotations[module.parent] @ attach)
        rotations.append(rotation)
    return positions, rotations


def build_spec(
    body: Body,
    preset: PhysicsPreset,
    terrain: Terrain | None = None,
) -> tuple[mujoco.MjSpec, list[int], list[float]]:
    """The model as an MjSpec, plus per-actuator parameter index and phase offset."""
    terrain = terrain or make_terrain(TerrainSettings())
    spec = mujoco.MjSpec()
    spec.modelname = "robofarm"
    spec.compiler.degree = False
    spec.option.integrator = _INTEGRATOR[preset.integrator]
    spec.option.timestep = preset.timestep
    spec.option.cone = _CONE[preset.cone]
    spec.option.iterations = preset.iterations
    spec.option.ls_iterations = preset.ls_iterations
    spec.option.tolerance = preset.tolerance

    ts = terrain.settings
    spec.add_hfield(
        name="terrain",
        size=[ts.size / 2, ts.size / 2, max(terrain.top, 1e-3), 0.5],
        nrow=ts.grid,
        ncol=ts.grid,
        userdata=terrain.normalized().ravel().tolist(),
    )
    world = spec.worldbody
    world.add_light(pos=[0, 0, 5], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    world.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        contype=GROUND_CONTYPE,
        conaffinity=GROUND_CONAFFINITY,
        rgba=[0.45, 0.55, 0.4, 1.0],
    )

    positions, rotations = _module_frames(body)
    core = world.add_body(name="core", pos=[ts.start_x, 0.0, 1.0])
    core.add_freejoint(name="root")
    core.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[0, -1.5, 1])

    # The MuJoCo body each module's rigid parts belong to, with that body's frame in core frame.
    owner: dict[int, tuple[mujoco.MjsBody, FloatArray, FloatArray]] = {
        0: (core, np.zeros(3), np.eye(3))
    }
    carries: dict[int, tuple[mujoco.MjsBody, FloatArray, FloatArray]] = {}
    hinge_param: list[int] = []
    phase_offset: list[float] = []
    opposite = body.mirror_phase == "opposite"

    for module in body.modules:
        if module.parent is not None:
            parent = body.modules[module.parent]
            owner[module.index] = (
                carries[parent.index] if parent.kind == "hinge" else owner[parent.index]
            )
        mj_body, body_pos, body_rot = owner[module.index]
        pos, rot = positions[module.index], rotations[module.index]
        servo: tuple[mujoco.MjsBody, FloatArray, FloatArray] | None = None
        if module.kind == "hinge":
            joint_pos = pos + rot @ np.array([geo.HINGE_JOINT_X, 0.0, 0.0])
            servo_body = mj_body.add_body(
                name=f"servo{module.index}",
                pos=(body_rot.T @ (joint_pos - body_pos)).tolist(),
                quat=_quat(body_rot.T @ rot).tolist(),
            )
            servo_body.add_joint(
                name=f"hinge{module.index}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0.0, 1.0, 0.0],
                range=[-geo.HINGE_RANGE, geo.HINGE_RANGE],
                armature=geo.HINGE_ARMATURE,
            )
            servo = (servo_body, joint_pos, rot)
            carries[module.index] = servo
            actuator = spec.add_actuator(
                name=f"servo{module.index}",
                target=f"hinge{module.index}",
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
            )
            actuator.set_to_position(kp=geo.SERVO_KP, kv=geo.SERVO_KV)
            actuator.ctrlrange = [-geo.HINGE_RANGE, geo.HINGE_RANGE]
            actuator.ctrllimited = True
            if module.hinge_index is None:
                raise ValueError(f"body: hinge {module.path} has no parameter index")
            hinge_param.append(module.hinge_index)
            phase_offset.append(np.pi if (opposite and module.mirrored) else 0.0)
        for part in geo.PARTS[module.kind]:
            target, t_pos, t_rot = (
                servo if (part.moves and servo is not None) else owner[module.index]
            )
            centre = pos + rot @ np.array(part.centre)
            collides = module.kind != "hinge" or part.name in HINGE_CONTACTS[preset.hinge_contacts]
            target.add_geom(
                name=f"{part.name}{module.index}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[s / 2 for s in part.size],
                pos=(t_rot.T @ (centre - t_pos)).tolist(),
                quat=_quat(t_rot.T @ rot).tolist(),
                mass=part.mass,
                contype=ROBOT_CONTYPE if collides else 0,
                conaffinity=ROBOT_CONAFFINITY if collides else 0,
                friction=[1.0, 0.005, 0.0001],
                rgba=list(_COLOURS[part.name]),
            )
    return spec, hinge_param, phase_offset


def _lowest_point_and_footprint(
    model: mujoco.MjModel, data: mujoco.MjData
) -> tuple[float, float, float, float, float]:
    """Lowest z and x-y extent over the robot's box corners, in the current pose."""
    zmin, xs, ys = np.inf, [], []
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        half = model.geom_size[g]
        rot = data.geom_xmat[g].reshape(3, 3)
        reach = np.abs(rot) @ half
        centre = data.geom_xpos[g]
        zmin = min(zmin, centre[2] - reach[2])
        xs += [centre[0] - reach[0], centre[0] + reach[0]]
        ys += [centre[1] - reach[1], centre[1] + reach[1]]
    return float(zmin), min(xs), max(xs), min(ys), max(ys)


def compile_robot(body: Body, preset: PhysicsPreset, terrain: Terrain | None = None) -> RobotModel:
    """Compile and place the robot with its lowest point 0.1 m above the ground under it.

    Every simulation starts from a compiled robot, so this is where the native collision
    filter is put in place (once per process; it changes no result, only the time).
    """
    collision.install()
    terrain = terrain or make_terrain(TerrainSettings())
    spec, hinge_param, phase_offset = build_spec(body, preset, terrain)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    zmin, x0, x1, y0, y1 = _lowest_point_and_footprint(model, data)
    ground = terrain.max_height_in(x0, x1, y0, y1)
    start = model.qpos0.copy()
    start[2] += ground + START_CLEARANCE - zmin
    return RobotModel(
        model=model,
        hinge_param=np.array(hinge_param, dtype=np.int64),
        phase_offset=np.array(phase_offset, dtype=np.float64),
        start_qpos=start,
        core_body=model.body("core").id,
    )


def mjcf(body: Body, preset: PhysicsPreset, terrain: Terrain | None = None) -> str:
    """MJCF text of the robot standing at its start, for MuJoCo's viewer."""
    robot = compile_robot(body, preset, terrain)
    spec, _, _ = build_spec(body, preset, terrain)
    spec.body("core").pos = robot.start_qpos[:3].tolist()
    xml: str = spec.to_xml()
    return xml
