"""One evaluation: the sine controller drives a compiled robot for the preset's duration.

The controller is open loop (a function of time only), so the whole 20-Hz target table is
computed up front with numpy and the run is one ``mj_step(..., n)`` call between control
events (``worker.schedule``): Python touches the simulation about 750 times in 30 s, not
30,000, which keeps the evaluation within a few percent of raw MuJoCo stepping
(``robofarm bench sim``). Under the ``paper`` model the controller acts where the paper's
loop acts, its sine clock starting at 0 on the first call and advancing 0.2 rad a call
(``sine_brain_simple.py:52-57``), and the score is the paper's (``worker.fitness``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import pairwise

import mujoco
import numpy as np
import numpy.typing as npt

from robofarm.robot import Body, Genome, develop, parameters
from robofarm.worker.fitness import ZeroedBy, paper_score
from robofarm.worker.geometry import HINGE_RANGE
from robofarm.worker.model import Ground, RobotModel, compile_robot
from robofarm.worker.presets import PhysicsPreset
from robofarm.worker.schedule import Schedule, paper_schedule, v1_schedule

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
    free but still count as an evaluation. ``displacement`` is the raw forward displacement
    and ``zeroed_by`` the rule that set the fitness to 0 in its place (the paper's outlier
    and fall rules, or an unstable simulation); the ``v1`` model has no such rules.
    """

    fitness: float
    unstable: bool
    simulated: bool
    seconds: float
    displacement: float = 0.0
    outliers: int = 0
    zeroed_by: ZeroedBy | None = None


def schedule_of(robot: RobotModel, preset: PhysicsPreset) -> Schedule:
    if robot.model_kind == "v1":
        return v1_schedule(preset.steps_per_control, preset.control_updates)
    return paper_schedule(preset.timestep, preset.duration, preset.control_hz)


def control_table(robot: RobotModel, params: FloatArray, preset: PhysicsPreset) -> FloatArray:
    """Targets for every control call: A sin(4 t + 2 pi P + offset), clipped to the range.

    ``paper``: t is the paper's sine clock, 0 at the first call and grown by the control
    period times 4 rad/s per call (summed as the paper sums it); ``v1``: the call's time.
    """
    amplitude = params[0::2][robot.hinge_param]
    phase = params[1::2][robot.hinge_param]
    calls = len(schedule_of(robot, preset).control)
    if robot.model_kind == "v1":
        t = np.arange(calls, dtype=np.float64)[:, None] / preset.control_hz
        targets = amplitude * np.sin(FREQUENCY * t + 2.0 * np.pi * phase + robot.phase_offset)
    else:
        increment = (1.0 / preset.control_hz) * FREQUENCY
        clock = np.cumsum(np.full(calls, increment))[:, None] - increment
        targets = amplitude * np.sin(clock + (phase * 2 * np.pi + robot.phase_offset))
    table: FloatArray = np.clip(targets, -HINGE_RANGE, HINGE_RANGE)
    return table


class FrameHook:
    """Calls ``on_frame(k, data)`` when the trial reaches ``steps[k]``, for drawing it.

    The simulator steps in blocks between control events; a hook splits a block where a
    frame falls, which changes nothing in the trajectory (``mj_step(m, d, n)`` is n single
    steps), so a recorded trial is the evaluated one bit for bit. ``data`` is the
    simulator's own: a hook reads it and must never write to it. Used once: it keeps its
    place in ``steps``.
    """

    def __init__(
        self, *, steps: Sequence[int], on_frame: Callable[[int, mujoco.MjData], None]
    ) -> None:
        values = tuple(int(s) for s in steps)
        if any(s < 0 for s in values) or any(b <= a for a, b in pairwise(values)):
            raise ValueError("steps: must be distinct step indices >= 0 in increasing order")
        self.steps = values
        self.on_frame = on_frame
        self._next = 0

    def advance(self, model: mujoco.MjModel, data: mujoco.MjData, done: int, target: int) -> None:
        """Step from step ``done`` to ``target``, stopping at each frame on the way."""
        steps, at = self.steps, done
        while self._next < len(steps) and steps[self._next] <= target:
            frame = steps[self._next]
            if frame > at:
                mujoco.mj_step(model, data, frame - at)
                at = frame
            self.on_frame(self._next, data)
            self._next += 1
        if target > at:
            mujoco.mj_step(model, data, target - at)


class Simulator:
    """Evaluates one compiled robot many times (the learner's 30 samples reuse its data)."""

    def __init__(self, *, robot: RobotModel, preset: PhysicsPreset) -> None:
        self.robot = robot
        self.preset = preset
        self.data = mujoco.MjData(robot.model)
        self.schedule = schedule_of(robot, preset)
        self._events = self.schedule.events()

    @property
    def dimension(self) -> int:
        """The shortest parameter vector that drives every built hinge (a genome's own may
        be longer: pairs of hinges that were not built drive nothing)."""
        return 2 * (int(self.robot.hinge_param.max()) + 1) if self.robot.model.nu else 0

    def evaluate(
        self,
        params: Sequence[float] | FloatArray,
        *,
        start_offset: float = 0.0,
        frames: FrameHook | None = None,
    ) -> Evaluation:
        """Forward displacement (m) of the core along +x; ``start_offset`` shifts the start;
        ``frames`` watches the trial (``robofarm.worker.render``) without changing it."""
        return self._run(params, start_offset, None, frames)

    def step_controls(self, params: Sequence[float] | FloatArray) -> FloatArray:
        """The ctrl of every step as the evaluation sets it (0 before the first call), for
        ``mujoco.rollout`` of the very same motion."""
        table = control_table(self.robot, np.asarray(params, dtype=np.float64), self.preset)
        controls = np.zeros((self.schedule.steps, self.robot.model.nu))
        bounds = [*self.schedule.control, self.schedule.steps]
        for k in range(len(self.schedule.control)):
            controls[bounds[k] : bounds[k + 1]] = table[k]
        return controls

    def trajectory(self, params: Sequence[float] | FloatArray) -> FloatArray:
        """qpos, qvel and the contact count after every block of steps between events, for
        tests that compare whole trajectories."""
        states: list[FloatArray] = []
        self._run(params, 0.0, states, None)
        return np.array(states)

    def _run(
        self,
        params: Sequence[float] | FloatArray,
        start_offset: float,
        states: list[FloatArray] | None,
        frames: FrameHook | None,
    ) -> Evaluation:
        started = time.perf_counter()
        values = np.asarray(params, dtype=np.float64)
        if values.ndim != 1 or values.size < self.dimension or values.size % 2:
            raise ValueError(
                f"params: expected an even number of values, at least {self.dimension}, "
                f"got shape {values.shape}"
            )
        if self.robot.model.nu == 0:
            return Evaluation(0.0, False, False, time.perf_counter() - started)
        model, data, preset = self.robot.model, self.data, self.preset
        table = control_table(self.robot, values, preset)
        mujoco.mj_resetData(model, data)
        data.qpos[:] = self.robot.start_qpos
        data.qpos[0] += start_offset
        paper = self.robot.model_kind != "v1"
        if paper:
            mujoco.mj_forward(model, data)  # as the paper's loop does before its first sample
        if frames is not None:
            frames.advance(model, data, 0, 0)  # the start (v1: positions not computed yet)
        qpos = data.qpos
        # The paper reads the core's position from xpos, which mj_step leaves at the
        # kinematics it computed before integrating: the samples lag qpos by a step, as
        # in the paper's loop (``_simulation_state_impl.py:45, 74-87``). v1 reads qpos.
        where = data.xpos[self.robot.core_body] if paper else qpos
        x_start = float(where[0])
        track: list[tuple[float, float]] = [(x_start, float(where[1]))]
        ctrl = data.ctrl
        unstable = False
        done = 0
        for n, (step, call, sample) in enumerate(self._events):
            if step > done:
                if frames is None:
                    mujoco.mj_step(model, data, step - done)
                else:
                    frames.advance(model, data, done, step)
                done = step
                if states is not None:
                    states.append(np.concatenate([data.qpos, data.qvel, [data.ncon]]))
            # After every tenth block of steps (v1: the same checks as ever).
            if n >= 1 and (n - 1) % CHECK_EVERY == 0 and not _healthy(data):
                unstable = True
                break
            if call >= 0:
                ctrl[:] = table[call]
            if sample:
                track.append((float(where[0]), float(where[1])))
        if not unstable and self.schedule.steps > done:
            if frames is None:
                mujoco.mj_step(model, data, self.schedule.steps - done)
            else:
                frames.advance(model, data, done, self.schedule.steps)
            if states is not None:
                states.append(np.concatenate([data.qpos, data.qvel, [data.ncon]]))
        if not unstable and not _healthy(data):
            unstable = True
        seconds = time.perf_counter() - started
        if unstable:
            return Evaluation(0.0, True, True, seconds, zeroed_by="unstable")
        displacement = float(where[0]) - x_start
        if not paper:
            return Evaluation(displacement, False, True, seconds, displacement)
        track.append((float(where[0]), float(where[1])))
        score = paper_score(np.array(track), displacement, float(where[2]))
        return Evaluation(
            score.fitness, False, True, seconds, displacement, score.outliers, score.zeroed_by
        )


def _healthy(data: mujoco.MjData) -> bool:
    if any(data.warning[w].number for w in _BAD):
        return False
    speed = float(np.max(np.abs(data.qvel))) if data.qvel.size else 0.0
    return math.isfinite(speed) and speed < MAX_SPEED


def simulator_for(body: Body, preset: PhysicsPreset, terrain: Ground | None = None) -> Simulator:
    return Simulator(robot=compile_robot(body, preset, terrain), preset=preset)


def evaluate_genome(
    genome: Genome,
    preset: PhysicsPreset,
    *,
    params: Sequence[float] | None = None,
    terrain: Ground | None = None,
) -> Evaluation:
    """One trial of a genome with its own parameters (or ``params`` in their place)."""
    body = develop(genome)
    values = parameters(genome) if params is None else tuple(params)
    return simulator_for(body, preset, terrain).evaluate(values)
