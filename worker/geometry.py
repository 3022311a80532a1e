"""RoboGen module geometry (as in Revolve2 v1) and where children attach, in metres.

Each module's local frame has its origin on the face it hangs from and its x axis pointing
away from the parent; the core's origin is its centre. Bricks are fused into the body of
whatever they hang from, so a robot has one MuJoCo body per hinge plus the core: rigid
chains cost the solver nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

CORE_SIZE = 0.089
CORE_MASS = 0.250
CORE_ATTACH = 0.0445

BRICK_SIZE = 0.0603
BRICK_MASS = 0.030

HINGE_FRAME_SIZE = (0.018, 0.053, 0.0166)
HINGE_FRAME_MASS = 0.011
SERVO1_SIZE = (0.0583, 0.0512, 0.020)
SERVO1_MASS = 0.058
SERVO2_SIZE = (0.002, 0.053, 0.053)
SERVO2_MASS = 0.020
HINGE_RANGE = 1.047197551
HINGE_ARMATURE = 0.02
SERVO_KP = 5.0
SERVO_KV = 0.05

# Along the hinge's x axis: frame bracket, then the rotation axis at the bracket's end,
# then the two servo boxes, then the child's face.
HINGE_JOINT_X = HINGE_FRAME_SIZE[0]
SERVO1_X = HINGE_JOINT_X + SERVO1_SIZE[0] / 2
SERVO2_X = HINGE_JOINT_X + SERVO1_SIZE[0] + SERVO2_SIZE[0] / 2
HINGE_CHILD_X = HINGE_JOINT_X + SERVO1_SIZE[0] + SERVO2_SIZE[0]

_H = BRICK_SIZE / 2

ATTACH_POINTS: dict[str, dict[str, tuple[float, float, float]]] = {
    "core": {
        "front": (CORE_ATTACH, 0.0, 0.0),
        "back": (-CORE_ATTACH, 0.0, 0.0),
        "left": (0.0, CORE_ATTACH, 0.0),
        "right": (0.0, -CORE_ATTACH, 0.0),
    },
    "brick": {
        "front": (BRICK_SIZE, 0.0, 0.0),
        "left": (_H, _H, 0.0),
        "right": (_H, -_H, 0.0),
        "up": (_H, 0.0, _H),
        "down": (_H, 0.0, -_H),
    },
    "hinge": {"front": (HINGE_CHILD_X, 0.0, 0.0)},
}


@dataclass(frozen=True, slots=True)
class BoxPart:
    """One collision box of a module, in the module's local frame."""

    name: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    mass: float
    moves: bool  # True for the servo side of a hinge, which turns with the joint


PARTS: dict[str, tuple[BoxPart, ...]] = {
    "core": (BoxPart("core", (0.0, 0.0, 0.0), (CORE_SIZE,) * 3, CORE_MASS, False),),
    "brick": (BoxPart("brick", (_H, 0.0, 0.0), (BRICK_SIZE,) * 3, BRICK_MASS, False),),
    "hinge": (
        BoxPart(
            "frame", (HINGE_FRAME_SIZE[0] / 2, 0.0, 0.0), HINGE_FRAME_SIZE, HINGE_FRAME_MASS, False
        ),
        BoxPart("servo1", (SERVO1_X, 0.0, 0.0), SERVO1_SIZE, SERVO1_MASS, True),
        BoxPart("servo2", (SERVO2_X, 0.0, 0.0), SERVO2_SIZE, SERVO2_MASS, True),
    ),
}
