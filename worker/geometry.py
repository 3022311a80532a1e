"""RoboGen module geometry (as in Revolve2 v1) and where children attach, in metres.

Each module's local frame has its origin on the face it hangs from and its x axis pointing
away from the parent; the core's origin is its centre. Bricks are fused into the body of
whatever they hang from, so a robot has one MuJoCo body per hinge plus the core: rigid
chains cost the solver nothing.

Two hinge layouts exist. ``PAPER_LAYOUT`` is where the paper's builder puts the parts
(``_active_hinge_v1.py:20-41``, ``_active_hinge_builder.py:50-141``): the joint 34.525 mm
from the parent's face, the servo box centred 18 mm past the joint, the child's face at
83.675 mm, and a frame bracket 16.5891 mm thick. ``V1_LAYOUT`` is robofarm's first reading
of the nominal sizes (the joint at the end of the bracket, 18 mm, the child at 78.3 mm), kept
because runs recorded with the ``paper-v1`` and ``fast-v1`` physics must still reproduce.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

CORE_SIZE = 0.089
CORE_MASS = 0.250
CORE_ATTACH = 0.0445

BRICK_SIZE = 0.0603
BRICK_MASS = 0.030

HINGE_FRAME_MASS = 0.011
SERVO1_SIZE = (0.0583, 0.0512, 0.020)
SERVO1_MASS = 0.058
SERVO2_SIZE = (0.002, 0.053, 0.053)
SERVO2_MASS = 0.020
HINGE_RANGE = 1.047197551
HINGE_ARMATURE = 0.02
SERVO_KP = 5.0
SERVO_KV = 0.05

_H = BRICK_SIZE / 2


@dataclass(frozen=True, slots=True)
class BoxPart:
    """One collision box of a module, in the module's local frame."""

    name: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    mass: float
    moves: bool  # True for the servo side of a hinge, which turns with the joint


@dataclass(frozen=True, slots=True, kw_only=True)
class HingeLayout:
    """Where a hinge's parts sit along its x axis, measured from the parent's face."""

    name: str
    frame_size: tuple[float, float, float]
    joint_x: float
    servo1_x: float
    servo2_x: float
    child_x: float
    joint_range: float  # the joint's limit as the model holds it

    def __post_init__(self) -> None:
        if not 0.0 < self.joint_x < self.child_x:
            raise ValueError(f"joint_x: must lie in (0, child_x), got {self.joint_x}")

    @property
    def parts(self) -> dict[str, tuple[BoxPart, ...]]:
        return _parts(self)

    @property
    def attach_points(self) -> dict[str, dict[str, tuple[float, float, float]]]:
        return _attach_points(self)


V1_LAYOUT = HingeLayout(
    name="v1",
    frame_size=(0.018, 0.053, 0.0166),
    joint_x=0.018,
    servo1_x=0.018 + SERVO1_SIZE[0] / 2,
    servo2_x=0.018 + SERVO1_SIZE[0] + SERVO2_SIZE[0] / 2,
    child_x=0.018 + SERVO1_SIZE[0] + SERVO2_SIZE[0],
    joint_range=HINGE_RANGE,
)
# The paper's ActiveHingeV1: frame offset 0.04525 (its half, 22.625 mm, is where the parent's
# attachment puts the hinge's origin), joint offset 0.0119, servo offsets 0.0299 and 0.01,
# child offset 0.03115 (from the servo), frame bracket 0.018 x 0.053 x 0.0165891. The joint
# range reaches MuJoCo through its XML writer, which keeps 6 significant digits: 1.0472.
PAPER_LAYOUT = HingeLayout(
    name="paper",
    frame_size=(0.018, 0.053, 0.0165891),
    joint_x=0.022625 + 0.0119,
    servo1_x=0.022625 + 0.0119 + 0.018,
    servo2_x=0.022625 + 0.0299 + 0.03115 - SERVO2_SIZE[0] / 2,
    child_x=0.022625 + 0.0299 + 0.03115,
    joint_range=1.0472,
)


@cache
def _parts(layout: HingeLayout) -> dict[str, tuple[BoxPart, ...]]:
    frame = layout.frame_size
    return {
        "core": (BoxPart("core", (0.0, 0.0, 0.0), (CORE_SIZE,) * 3, CORE_MASS, False),),
        "brick": (BoxPart("brick", (_H, 0.0, 0.0), (BRICK_SIZE,) * 3, BRICK_MASS, False),),
        "hinge": (
            BoxPart("frame", (frame[0] / 2, 0.0, 0.0), frame, HINGE_FRAME_MASS, False),
            BoxPart("servo1", (layout.servo1_x, 0.0, 0.0), SERVO1_SIZE, SERVO1_MASS, True),
            BoxPart("servo2", (layout.servo2_x, 0.0, 0.0), SERVO2_SIZE, SERVO2_MASS, True),
        ),
    }


@cache
def _attach_points(layout: HingeLayout) -> dict[str, dict[str, tuple[float, float, float]]]:
    return {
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
        "hinge": {"front": (layout.child_x, 0.0, 0.0)},
    }


# The v1 names other modules and tests read.
HINGE_FRAME_SIZE = V1_LAYOUT.frame_size
HINGE_JOINT_X = V1_LAYOUT.joint_x
SERVO1_X = V1_LAYOUT.servo1_x
SERVO2_X = V1_LAYOUT.servo2_x
HINGE_CHILD_X = V1_LAYOUT.child_x
ATTACH_POINTS = V1_LAYOUT.attach_points
PARTS = V1_LAYOUT.parts
