"""One evaluation: the sine controller drives a compiled robot for the preset's duration.

The controller is open loop (a function of time only), so the whole 20-Hz target table is
computed up front with numpy and the run is one ``mj_step(..., nstep)`` call per control
period: Python touches the simulation 600 times in 30 s, not 30,000, which keeps the
evaluation within a few percent of raw MuJoCo stepping (``robofarm bench sim``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from robot import Body, Genome, develop, parameters
from worker.geometry import HINGE_RANGE
from worker.model import RobotModel, compile_robot
from worker.presets import PhysicsPreset
from worker.terrain import Terrain

FloatArray = npt.NDArray[np.float64]

FREQUENCY = 4.0  # rad/s of the paper's sine controller
MAX_SPEED = 100.0  # any generalized velocity above this (m/s or rad/s) is a blow-up
CHECK_EVERY = 10  # control periods between stability checks
_BAD = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


@dataclass(frozen=True, slots=True)
class Evaluation:
    """The outcome of one simulated trial.

    ``unstable`` runs score 0 and are flagged rather than raised: one bad robot must never
    stop a generation. ``simulated`` is False for robots without hinges, which score 0 for
    free but still count as an evaluation.
    """

    fitness: float
    unstable: bool
    simulated: bool
    seconds: float


def control_table(robot: RobotModel, params: FloatArray, preset: PhysicsPreset) -> FloatArray:
    """Targets for every control period: A sin(4 t + 2 pi P + offset), clipped to the range."""
    amplitude = params[0::2][robot.hinge_param]
    phase = params[1::2][robot.hinge_param]
    t = np.arange(preset.control_updates, dtype=np.float64)[:, None] / preset.control_hz
    targets = amplitude * np.sin(FREQUENCY * t + 2.0 * np.pi * phase + robot.phase_offset)
    table: FloatArray = np.clip(targets, -HINGE_RANGE, HINGE_RANGE)
    return table


class Simulator:
    """Evaluates one compiled robot many times (the learner's 30 samples reuse its data)."""

    def __init__(self, *, robot: RobotModel, preset: PhysicsPreset) -> None:
        self.robot = robot
        self.preset = preset
        self.data = mujoco.MjData(robot.model)

    @property
    def dimension(self) -> int:
        return 2 * (int(self.robot.hinge_param.max()) + 1) if self.robot.model.nu else 0

    def evaluate(
        self, params: Sequence[float] | FloatArray, *, start_offset: float = 0.0
    ) -> Evaluation:
        """Forward displacement (m) of the core along +x; ``start_offset`` shifts the start."""
        started = time.perf_counter()
        values = np.asarray(params, dtype=np.float64)
        if values.shape != (self.dimension,):
            raise ValueError(f"params: expected {self.dimension} values, got {values.shape}")
        if self.robot.model.nu == 0:
            return Evaluation(0.0, False, False, time.perf_counter() - started)
        model, data, preset = self.robot.model, self.data, self.preset
        table = control_table(self.robot, values, preset)
        mujoco.mj_resetData(model, data)
        data.qpos[:] = self.robot.start_qpos
        data.qpos[0] += start_offset
        x_start = float(data.qpos[0])
        nstep = preset.steps_per_control
        ctrl = data.ctrl
        unstable = False
        for k in range(preset.control_updates):
            ctrl[:] = table[k]
            mujoco.mj_step(model, data, nstep)
            if k % CHECK_EVERY == 0 and not _healthy(data):
                unstable = True
                break
        if not unstable and not _healthy(data):
            unstable = True
        fitness = 0.0 if unstable else float(data.qpos[0]) - x_start
        return Evaluation(fitness, unstable, True, time.perf_counter() - started)


def _healthy(data: mujoco.MjData) -> bool:
    if any(data.warning[w].number for w in _BAD):
        return False
    speed = float(np.max(np.abs(data.qvel))) if data.qvel.size else 0.0
    return math.isfinite(speed) and speed < MAX_SPEED


def simulator_for(body: Body, preset: PhysicsPreset, terrain: Terrain | None = None) -> Simulator:
    return Simulator(robot=compile_robot(body, preset, terrain), preset=preset)


def evaluate_genome(
    genome: Genome,
    preset: PhysicsPreset,
    *,
    params: Sequence[float] | None = None,
    terrain: Terrain | None = None,
) -> Evaluation:
    """One trial of a genome with its own parameters (or ``params`` in their place)."""
    body = develop(genome)
    values = parameters(genome) if params is None else tuple(params)
    return simulator_for(body, preset, terrain).evaluate(values)
