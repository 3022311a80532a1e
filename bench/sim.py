"""``robofarm bench sim``: what one evaluation costs against MuJoCo stepping alone.

Ratios measured in one process, never timed tests: the evaluation against raw
``mj_step(nstep)``, against ``mujoco.rollout`` of the same controls, and with MuJoCo's own
height-field collision in place of robofarm's native filter.
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np
from mujoco import rollout

from robofarm import robot
from robofarm.bench.common import bench_robot
from robofarm.worker import collision
from robofarm.worker.presets import PRESETS
from robofarm.worker.simulation import simulator_for


def bench_sim(*, repeats: int = 5, duration: float | None = None) -> dict[str, object]:
    """Seconds per evaluation, raw ``mj_step(nstep)`` against the full evaluation, per preset.

    Both are timed in CPU seconds of this process (``time.process_time``), interleaved, and
    the fastest repeat of each is kept: on a shared machine wall time mostly measures the
    neighbours, while the minimum CPU time is the cost of the work itself.
    """
    genome = bench_robot()
    body = robot.develop(genome)
    params = robot.parameters(genome)
    out: dict[str, object] = {
        "robot": {"modules": body.size, "hinges": body.hinge_count, "mujoco": mujoco.__version__},
        "native_collision": collision.install().reason,
        "repeats": repeats,
        "note": (
            "raw = mj_step(nstep) of the robot with no control updates (it rests); rollout = "
            "mujoco.rollout of the evaluation's own per-step controls (the same motion, all "
            "in C). A walking robot and a resting one make different contacts, so only "
            "evaluation/rollout isolates the project's overhead. stock_collision "
            "= the evaluation with MuJoCo's own height-field collision instead of robofarm's "
            "native filter (worker/collision.py), which gives the same fitness."
        ),
    }
    for name in ("paper", "fast"):
        preset = PRESETS[name]
        if duration is not None:
            preset = preset.with_duration(duration)
        sim = simulator_for(body, preset)
        model, data = sim.robot.model, sim.data
        # The same motion stepped entirely in C: mujoco.rollout with the per-step controls
        # the evaluation holds for each 20-Hz period. A robot at rest (raw) costs less to
        # simulate than a walking one, so only this baseline isolates our own overhead.
        mujoco.mj_resetData(model, data)
        data.qpos[:] = sim.robot.start_qpos
        full_physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
        initial = np.zeros(mujoco.mj_stateSize(model, full_physics))
        mujoco.mj_getState(model, data, initial, full_physics)
        controls = sim.step_controls(params)[None]
        rollout_data = mujoco.MjData(model)
        raw: list[float] = []
        full: list[float] = []
        same: list[float] = []
        stock: list[float] = []
        identical = True
        for _ in range(repeats):
            started = time.process_time()
            rollout.rollout(model, rollout_data, initial[None], controls)
            same.append(time.process_time() - started)
            started = time.process_time()
            mujoco.mj_resetData(model, data)
            data.qpos[:] = sim.robot.start_qpos
            mujoco.mj_step(model, data, sim.schedule.steps)
            raw.append(time.process_time() - started)
            started = time.process_time()
            filtered = sim.evaluate(params).fitness
            full.append(time.process_time() - started)
            # The same evaluation with MuJoCo's own height-field collision in the table.
            collision.uninstall()
            try:
                started = time.process_time()
                identical &= sim.evaluate(params).fitness == filtered
                stock.append(time.process_time() - started)
            finally:
                collision.install()
        a, b, c = min(raw), min(full), min(same)
        out[name] = {
            "integrator": preset.integrator,
            "timestep": preset.timestep,
            "steps": sim.schedule.steps,
            "raw_mj_step_seconds": round(a, 4),
            "evaluation_seconds": round(b, 4),
            "evaluation_seconds_median": round(statistics.median(full), 4),
            "rollout_same_controls_seconds": round(c, 4),
            "ratio_evaluation_to_raw": round(b / a, 4),
            "ratio_evaluation_to_rollout": round(b / c, 4),
            "stock_collision_evaluation_seconds": round(min(stock), 4),
            "native_filter_speedup": round(min(stock) / b, 3),
            "native_filter_same_fitness": identical,
        }
    return out
