"""The paper's own compiled model, replayed in the installed MuJoCo: the version floor.

A 30-s walk is chaotic, so even the paper's exact model does not give the paper's numbers
once MuJoCo's version changes (the paper ran 2.3.7). ``paper-model GENOME --xml --hfield``
hands over the very MJCF string and height field the paper's pipeline compiles; this module
loads them in this process's MuJoCo and drives them as the paper's loop does (its control
and sample schedule, its sine clock, its clip, its xpos samples, its score:
``worker.schedule``, ``worker.fitness``). The rank correlation of the replay with the
paper's own scores, on the same robots, is the floor no port to this MuJoCo can beat;
``robofarm bench paper --replay`` reports it beside robofarm's own figure.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robofarm.worker.fitness import paper_score
from robofarm.worker.schedule import paper_schedule

CONTROL_HZ = 20.0
FREQUENCY = 4.0


def _dump(reference: Path, genome: Path, env: str, tmp: Path) -> tuple[str, dict[str, Any], Path]:
    tool = str(reference / "paper-model")
    facts = subprocess.run(
        [tool, "--env", env, str(genome)], check=True, capture_output=True, text=True
    ).stdout
    heights = tmp / "heights.npy"
    xml = subprocess.run(
        [tool, "--env", env, str(genome), "--xml", "--hfield", str(heights)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return xml, json.loads(facts), heights


def replay(
    reference: Path, genome: Path, *, env: str = "rough", duration: float = 30.0
) -> dict[str, Any]:
    """The paper's model of ``genome`` simulated here: displacement, outliers, zeroed_by."""
    with tempfile.TemporaryDirectory() as tmp:
        xml, facts, heights = _dump(reference, genome, env, Path(tmp))
        model = mujoco.MjModel.from_xml_string(xml)
        model.hfield_data[:] = np.load(heights).ravel()
    hinges = facts["controller"]["hinges"]
    if not hinges:
        return {"displacement": None, "outliers": None, "zeroed_by": None, "simulated": False}
    data = mujoco.MjData(model)
    root = model.body(facts["robot"]["root_body"]).id
    schedule = paper_schedule(model.opt.timestep, duration, CONTROL_HZ)
    ctrl_index = np.array([h["ctrl_position"] for h in hinges])
    amplitude = np.array([h["amplitude"] for h in hinges])
    phase = np.array([h["phase"] + h["reverse_phase"] for h in hinges])
    limit = np.array([h["range"] for h in hinges])
    mujoco.mj_forward(model, data)
    xpos = data.xpos[root]
    start = xpos.copy()
    track = [(float(xpos[0]), float(xpos[1]))]
    clock = 0.0
    done = 0
    for step, call, sample in schedule.events():
        if step > done:
            mujoco.mj_step(model, data, step - done)
            done = step
        if call >= 0:
            data.ctrl[ctrl_index] = np.clip(amplitude * np.sin(clock + phase), -limit, limit)
            clock += (1.0 / CONTROL_HZ) * FREQUENCY
        if sample:
            track.append((float(xpos[0]), float(xpos[1])))
    mujoco.mj_step(model, data, schedule.steps - done)
    track.append((float(xpos[0]), float(xpos[1])))
    displacement = float(xpos[1] - start[1])  # the paper's fitness axis is world +y
    score = paper_score(np.array(track), displacement, float(xpos[2]))
    finite = bool(np.isfinite(data.qpos).all())
    return {
        "displacement": displacement if finite else None,
        "fitness": score.fitness if finite else 0.0,
        "outliers": score.outliers,
        "zeroed_by": score.zeroed_by,
        "simulated": True,
    }
