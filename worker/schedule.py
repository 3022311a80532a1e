"""When the controller acts and when the core's position is sampled, step by step.

The paper's simulator loop (``_simulate_scene.py:134-166``) checks, before every step,
``time >= last_control_time + control_step`` and then sets ``last_control_time =
floor(time / control_step) * control_step``; samples use the same rule at 5 Hz with
``int(time / sample_step) * sample_step``. Time is MuJoCo's running sum of the timestep,
so the floors land a step early or late now and then: the first control call comes at the
first step with t >= 0.05 s (until then every ctrl is 0), most calls are 50 steps apart, a
few 49 or 51. The loop runs while ``time < duration``. This module replays that loop's
arithmetic once per (timestep, duration) and returns the step indices, so a simulation can
advance with one ``mj_step(..., n)`` call between events and still act exactly where the
paper's loop acts (the sine's own clock advances by ``control_step * 4`` per call, not with
time). The ``v1`` model acts every control period from t = 0 and takes no samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

SAMPLE_HZ = 5.0


@dataclass(frozen=True, slots=True)
class Schedule:
    """``control`` and ``sample`` are the step indices before which each event happens; the
    initial state (step 0) and the final state are samples too (not listed)."""

    steps: int
    control: tuple[int, ...]
    sample: tuple[int, ...]

    def events(self) -> list[tuple[int, int, bool]]:
        """Both kinds merged in step order: (step, control call index or -1, take a sample),
        the control call first where both fall on one step, as in the paper's loop."""
        merged: dict[int, list[int]] = {}
        for k, step in enumerate(self.control):
            merged.setdefault(step, [-1, 0])[0] = k
        for step in self.sample:
            merged.setdefault(step, [-1, 0])[1] = 1
        return [(step, call, bool(sample)) for step, (call, sample) in sorted(merged.items())]


@lru_cache(maxsize=16)
def paper_schedule(timestep: float, duration: float, control_hz: float) -> Schedule:
    control_step = 1.0 / control_hz
    sample_step = 1.0 / SAMPLE_HZ
    time, last_control, last_sample = 0.0, 0.0, 0.0
    control: list[int] = []
    sample: list[int] = []
    step = 0
    while time < duration:
        if time >= last_control + control_step:
            last_control = math.floor(time / control_step) * control_step
            control.append(step)
        if time >= last_sample + sample_step:
            last_sample = int(time / sample_step) * sample_step
            sample.append(step)
        time += timestep
        step += 1
    return Schedule(steps=step, control=tuple(control), sample=tuple(sample))


@lru_cache(maxsize=16)
def v1_schedule(steps_per_control: int, control_updates: int) -> Schedule:
    control = tuple(k * steps_per_control for k in range(control_updates))
    return Schedule(steps=steps_per_control * control_updates, control=control, sample=())
