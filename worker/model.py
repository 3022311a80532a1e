"""A developed body becomes a MuJoCo model, built programmatically with MjSpec.

One MuJoCo body for the core and one per hinge's servo side; bricks and hinge brackets are
boxes fused into the body they hang from, as in the paper's URDF. Each hinge carries one
position actuator with ``kv``: the kp 5 position servo plus the kv 0.05 velocity servo with
target 0 of the paper's code, summed into one actuator since the two forces simply add.

Under the ``paper`` model (``docs/fidelity.md`` lists each item with the paper's file and
line) the model is the one the paper's pipeline ends up with, quirks included:

- the body fused to the core gets its mass and inertia from its boxes at 1000 kg/m3, because
  the paper's URDF import drops the root link's inertial; every other body keeps the
  nominal masses, its inertia that of its boxes;
- the hinge layout of the paper's builder (``geometry.PAPER_LAYOUT``);
- self-collision on: every robot box may touch every other box outside its own body and
  its parent, as MuJoCo's defaults do (only the preset's ``hinge_contacts`` removes boxes
  from all contacts, for cheaper physics);
- the paper's terrain turned into robofarm's frame, the robot started at the origin with its
  lowest point 0.1 m above z = 0.

The ``v1`` model is robofarm's first one (nominal masses, the v1 hinge layout, robot boxes
touching the ground only, its own terrain), kept for runs recorded with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from robofarm.robot import Body
from robofarm.worker import collision
from robofarm.worker import geometry as geo
from robofarm.worker.presets import HINGE_CONTACTS, PhysicsPreset
from robofarm.worker.terrain import (
    HeightField,
    Terrain,
    TerrainSettings,
    make_terrain,
    paper_terrain,
)

FloatArray = npt.NDArray[np.float64]
Ground = Terrain | HeightField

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
# v1: robot boxes touch the ground only.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
GROUND_CONTYPE, GROUND_CONAFFINITY = 1, 2
START_CLEARANCE = 0.1
ROOT_DENSITY = 1000.0  # MuJoCo's default geom density, which sets the paper's root body mass


@dataclass(frozen=True, slots=True)
class RobotModel:
    """A compiled robot on the terrain and what the controller needs to drive it.

    ``hinge_param`` maps each actuator to its genome parameter pair; ``phase_offset`` is 0
    or pi per actuator (pi for mirror copies when the genome's phases are opposite).
    ``model_kind`` is the preset's model, which decides the control timing and fitness rule.
    """

    model: mujoco.MjModel
    hinge_param: npt.NDArray[np.int64]
    phase_offset: FloatArray
    start_qpos: FloatArray
    core_body: int
    model_kind: str = "paper"


def _quat(matrix: FloatArray) -> FloatArray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(matrix, dtype=np.float64).ravel())
    return quat


def default_ground(preset: PhysicsPreset) -> Ground:
    if preset.model == "v1":
        return make_terrain(TerrainSettings())
    return paper_terrain(preset.terrain)


def _layout(preset: PhysicsPreset) -> geo.HingeLayout:
    return geo.V1_LAYOUT if preset.model == "v1" else geo.PAPER_LAYOUT


def _module_frames(
    body: Body, layout: geo.HingeLayout
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Each module's origin and rotation in the core's frame, at zero joint angles."""
    attach_points = layout.attach_points
    positions: list[FloatArray] = []
    rotations: list[FloatArray] = []
    for module in body.modules:
        rotation = module.matrix().astype(np.float64)
        if module.parent is None or module.slot is None:
            positions.append(np.zeros(3))
        else:
            parent = body.modules[module.parent]
            attach = np.array(attach_points[parent.kind][module.slot])
            positions.append(positions[module.parent] + rotations[module.parent] @ attach)
        rotations.append(rotation)
    return positions, rotations


def _add_ground(spec: mujoco.MjSpec, ground: Ground, *, self_collision: bool) -> None:
    if isinstance(ground, HeightField):
        size, rows, cols = list(ground.size), *ground.elevation.shape
        data = ground.elevation.ravel().tolist()
        pos, quat = [*ground.pos, 0.0], list(ground.quat)
    else:
        ts = ground.settings
        size = [ts.size / 2, ts.size / 2, max(ground.top, 1e-3), 0.5]
        rows = cols = ts.grid
        data = ground.normalized().ravel().tolist()
        pos, quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    spec.add_hfield(name="terrain", size=size, nrow=rows, ncol=cols, userdata=data)
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        pos=pos,
        quat=quat,
        contype=1 if self_collision else GROUND_CONTYPE,
        conaffinity=1 if self_collision else GROUND_CONAFFINITY,
        rgba=[0.45, 0.55, 0.4, 1.0],
    )


def _box_inertia(part: geo.BoxPart) -> FloatArray:
    a, b, c = part.size
    out: FloatArray = part.mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return out


def _paper_rotation(rot: FloatArray) -> FloatArray:
    """The matrix the paper's inertia code makes of a box's orientation.

    ``_rigid_body.py:187-207`` reads pyrr's (x, y, z, w) quaternion as (w, x, y, z), so a
    hinge bracket turned 90 degrees about its x axis is counted as turned about another
    axis; the result is applied as R^T I R (pyrr's ``*`` multiplies in reverse order).
    """
    w, x, y, z = _quat(rot)
    q0, q1, q2, q3 = x, y, z, w
    return np.array(
        [
            [2 * (q0 * q0 + q1 * q1) - 1, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), 2 * (q0 * q0 + q2 * q2) - 1, 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 2 * (q0 * q0 + q3 * q3) - 1],
        ]
    )


def _set_inertial(
    mj_body: mujoco.MjsBody, parts: list[tuple[geo.BoxPart, FloatArray, FloatArray]]
) -> None:
    """A body's inertial as the paper's URDF gives every link but the root.

    Nominal masses and their centre; the inertia as ``_rigid_body.py:103-148`` computes it:
    each box's inertia turned by :func:`_paper_rotation`, plus only the diagonal of the
    parallel-axis term (the products of inertia of off-axis boxes are left out).
    """
    mass = sum(part.mass for part, _, _ in parts)
    com = sum((part.mass * pos for part, pos, _ in parts), np.zeros(3)) / mass
    inertia = np.zeros((3, 3))
    for part, pos, rot in parts:
        r = pos - com
        turn = _paper_rotation(rot)
        shift = part.mass * np.diag(
            [r[1] ** 2 + r[2] ** 2, r[0] ** 2 + r[2] ** 2, r[0] ** 2 + r[1] ** 2]
        )
        inertia += turn.T @ _box_inertia(part) @ turn + shift
    mj_body.explicitinertial = True
    mj_body.mass = mass
    mj_body.ipos = com.tolist()
    mj_body.iquat = [1.0, 0.0, 0.0, 0.0]
    mj_body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]


def build_spec(
    body: Body,
    preset: PhysicsPreset,
    terrain: Ground | None = None,
) -> tuple[mujoco.MjSpec, list[int], list[float]]:
    """The model as an MjSpec, plus per-actuator parameter index and phase offset."""
    ground = terrain if terrain is not None else default_ground(preset)
    paper = preset.model != "v1"
    layout = _layout(preset)
    spec = mujoco.MjSpec()
    spec.modelname = "robofarm"
    spec.compiler.degree = False
    spec.option.integrator = _INTEGRATOR[preset.integrator]
    spec.option.timestep = preset.timestep
    spec.option.cone = _CONE[preset.cone]
    spec.option.iterations = preset.iterations
    spec.option.ls_iterations = preset.ls_iterations
    spec.option.tolerance = preset.tolerance

    world = spec.worldbody
    world.add_light(pos=[0, 0, 5], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    _add_ground(spec, ground, self_collision=paper)
    robot_contype = 1 if paper else ROBOT_CONTYPE
    robot_conaffinity = 1 if paper else ROBOT_CONAFFINITY

    positions, rotations = _module_frames(body, layout)
    start_x = 0.0 if isinstance(ground, HeightField) else ground.settings.start_x
    core = world.add_body(name="core", pos=[start_x, 0.0, 1.0])
    core.add_freejoint(name="root")
    core.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[0, -1.5, 1])

    # The MuJoCo body each module's rigid parts belong to, with that body's frame in core frame.
    owner: dict[int, tuple[mujoco.MjsBody, FloatArray, FloatArray]] = {
        0: (core, np.zeros(3), np.eye(3))
    }
    carries: dict[int, tuple[mujoco.MjsBody, FloatArray, FloatArray]] = {}
    # Per non-root MuJoCo body (paper model), its boxes in its own frame, for its inertia.
    inertials: dict[str, tuple[mujoco.MjsBody, list[tuple[geo.BoxPart, FloatArray, FloatArray]]]]
    inertials = {}
    hinge_param: list[int] = []
    phase_offset: list[float] = []
    opposite = body.mirror_phase == "opposite"
    parts_of = layout.parts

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
            joint_pos = pos + rot @ np.array([layout.joint_x, 0.0, 0.0])
            servo_body = mj_body.add_body(
                name=f"servo{module.index}",
                pos=(body_rot.T @ (joint_pos - body_pos)).tolist(),
                quat=_quat(body_rot.T @ rot).tolist(),
            )
            servo_body.add_joint(
                name=f"hinge{module.index}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0.0, 1.0, 0.0],
                range=[-layout.joint_range, layout.joint_range],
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
        for part in parts_of[module.kind]:
            target, t_pos, t_rot = (
                servo if (part.moves and servo is not None) else owner[module.index]
            )
            centre = pos + rot @ np.array(part.centre)
            collides = module.kind != "hinge" or part.name in HINGE_CONTACTS[preset.hinge_contacts]
            local_pos = t_rot.T @ (centre - t_pos)
            local_rot = t_rot.T @ rot
            geom = target.add_geom(
                name=f"{part.name}{module.index}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[s / 2 for s in part.size],
                pos=local_pos.tolist(),
                quat=_quat(local_rot).tolist(),
                contype=robot_contype if collides else 0,
                conaffinity=robot_conaffinity if collides else 0,
                friction=[1.0, 0.005, 0.0001],
                rgba=list(_COLOURS[part.name]),
            )
            if not paper:
                geom.mass = part.mass
            elif target is core:
                geom.density = ROOT_DENSITY
            else:
                entry = inertials.setdefault(target.name, (target, []))
                entry[1].append((part, local_pos, local_rot))
    for mj_body, parts in inertials.values():
        _set_inertial(mj_body, parts)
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


def _compile(spec: mujoco.MjSpec, ground: Ground) -> mujoco.MjModel:
    model = spec.compile()
    if isinstance(ground, HeightField):
        # The paper's raw heights, negative ones included (MjSpec normalises userdata).
        model.hfield_data[:] = ground.elevation.ravel()
    return model


def compile_robot(body: Body, preset: PhysicsPreset, terrain: Ground | None = None) -> RobotModel:
    """Compile and place the robot with its lowest point 0.1 m above the ground.

    ``paper``: above z = 0 at the origin, as the paper lifts its T-pose bounding box onto
    z = 0 and adds 0.1 m (``evaluator.py:73``). ``v1``: above the highest ground under it.
    Every simulation starts from a compiled robot, so this is where the native collision
    filter is put in place (once per process; it changes no result, only the time).
    """
    collision.install()
    ground = terrain if terrain is not None else default_ground(preset)
    spec, hinge_param, phase_offset = build_spec(body, preset, ground)
    model = _compile(spec, ground)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    zmin, x0, x1, y0, y1 = _lowest_point_and_footprint(model, data)
    start = model.qpos0.copy()
    if isinstance(ground, HeightField):
        start[2] += START_CLEARANCE - zmin
    else:
        start[2] += ground.max_height_in(x0, x1, y0, y1) + START_CLEARANCE - zmin
    return RobotModel(
        model=model,
        hinge_param=np.array(hinge_param, dtype=np.int64),
        phase_offset=np.array(phase_offset, dtype=np.float64),
        start_qpos=start,
        core_body=model.body("core").id,
        model_kind=preset.model,
    )


def mjcf(body: Body, preset: PhysicsPreset, terrain: Ground | None = None) -> str:
    """MJCF text of the robot standing at its start, for MuJoCo's viewer.

    MJCF height-field data is normalised to [0, 1] on loading, so the paper's raw heights
    are written as their normalised values with the height scale and the geom's z chosen to
    give back the same surface.
    """
    ground = terrain if terrain is not None else default_ground(preset)
    robot = compile_robot(body, preset, ground)
    spec, _, _ = build_spec(body, preset, ground)
    spec.body("core").pos = robot.start_qpos[:3].tolist()
    if isinstance(ground, HeightField):
        low, high = float(ground.elevation.min()), float(ground.elevation.max())
        span = high - low if high > low else 1.0
        field = spec.hfield("terrain")
        field.userdata = ((ground.elevation.ravel() - low) / span).tolist()
        field.size = [ground.half_x, ground.half_y, span * ground.scale, ground.base]
        spec.geom("ground").pos = [*ground.pos, low * ground.scale]
    xml: str = spec.to_xml()
    return xml
