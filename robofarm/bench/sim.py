"""Benchmarks that print JSON: ratios measured in one process, never timed tests."""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np
from mujoco import rollout

from robofarm import robot
from robofarm.worker import collision
from robofarm.worker.presets import PRESETS, get_preset
from robofarm.worker.simulation import simulator_for


def bench_robot(*, size: int = 20, min_hinges: int = 6, seed: int = 0) -> robot.Genome:
    """The first random genome (from ``seed`` on) of exactly ``size`` modules, enough hinges."""
    for s in range(seed, seed + 10_000):
        genome = robot.random_genome(np.random.default_rng(s))
        body = robot.develop(genome)
        if body.size == size and body.hinge_count >= min_hinges:
            return genome
    raise ValueError(f"size: no random genome of {size} modules with {min_hinges} hinges found")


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


def learn_robot(*, pairs: int = 10, seed: int = 0) -> robot.Genome:
    """The first random genome (from ``seed`` on) with ``pairs`` distinct hinges."""
    settings = robot.RandomGenomeSettings(hinge_probability=0.8)
    for s in range(seed, seed + 10_000):
        genome = robot.random_genome(np.random.default_rng(s), settings)
        if len(robot.hinges(genome)) == pairs:
            return genome
    raise ValueError(f"pairs: no random genome with {pairs} distinct hinges found")


def bench_learn(*, seed: int = 0, budget: int = 30, preset: str = "paper") -> dict[str, object]:
    """Optimizer time per sample against simulation time per sample for one robot's learning.

    The goal (optimizer <= 5 % of simulation) is stated for the ``paper`` physics, whose
    30-s trials are what the paper's robots paid for each sample.  Both wall seconds (what
    ``learn`` records) and CPU seconds of this process are given: on a shared machine the
    wall clock mostly measures the neighbours, CPU time the work itself.
    """
    from robofarm.worker.learning import LearningSettings, learn

    genome = learn_robot(seed=seed)
    body = robot.develop(genome)
    sim = simulator_for(body, get_preset(preset))
    settings = LearningSettings(budget=budget)
    simulation_cpu = 0.0

    def objective(x: np.ndarray) -> float:
        nonlocal simulation_cpu
        started = time.process_time()
        fitness = sim.evaluate(x).fitness
        simulation_cpu += time.process_time() - started
        return fitness

    started = time.process_time()
    result = learn(objective, robot.parameters(genome), settings=settings, seed=seed)
    optimizer_cpu = time.process_time() - started - simulation_cpu
    # Per evaluation, x0 included (it needs no suggestion), for both: the ratio is the share.
    per_sample = {
        "optimizer_seconds_per_sample": round(result.optimizer_seconds / budget, 4),
        "simulation_seconds_per_sample": round(result.simulation_seconds / budget, 4),
        "ratio_optimizer_to_simulation": round(
            result.optimizer_seconds / result.simulation_seconds, 4
        ),
        "cpu_optimizer_seconds_per_sample": round(optimizer_cpu / budget, 4),
        "cpu_simulation_seconds_per_sample": round(simulation_cpu / budget, 4),
        "cpu_ratio_optimizer_to_simulation": round(optimizer_cpu / simulation_cpu, 4),
    }
    return {
        "robot": {"modules": body.size, "hinges": body.hinge_count, "parameters": sim.dimension},
        "preset": preset,
        "duration_s": sim.preset.duration,
        "samples": budget,
        "learning": {
            "n_warmup": settings.n_warmup,
            "n_starts": settings.n_starts,
            "n_steps": settings.n_steps,
        },
        **per_sample,
        "goal": 0.05,
        "first_sample": result.samples[0].fitness,
        "best": result.best_fitness,
    }


def bench_fidelity(*, robots: int = 100, seed: int = 0, realisations: int = 1) -> dict[str, object]:
    from robofarm.fidelity import measure

    return measure(robots=robots, seed=seed, realisations=realisations)


def bench_diversity(*, seed: int = 0) -> dict[str, object]:
    """Both stored measures: zss (timed against the zss library) and, under ``paper``, the
    paper's top-down distance on 200 random genomes with its ratio to zss."""
    from robofarm.coordinator.diversity import bench_diversity as run
    from robofarm.coordinator.paper_ted import bench_paper_diversity

    return {**run(seed=seed), "paper": bench_paper_diversity(seed=seed)}


def bench_coordinator(*, quick: bool = False, seed: int = 0) -> dict[str, object]:
    """The coordinator's share of a generation (goal <= 1 %), on SQLite and PostgreSQL;
    ``quick`` times the real worker on 5 samples instead of 30 and scales."""
    from robofarm.coordinator.bench import bench_coordinator as run

    return run(worker_samples=5 if quick else None, seed=seed)
