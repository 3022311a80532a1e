"""Benchmarks that print JSON: ratios measured in one process, never timed tests."""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

import robot
from worker.presets import PRESETS
from worker.simulation import simulator_for


def bench_robot(*, size: int = 20, min_hinges: int = 6, seed: int = 0) -> robot.Genome:
    """The first random genome (from ``seed`` on) of exactly ``size`` modules, enough hinges."""
    for s in range(seed, seed + 10_000):
        genome = robot.random_genome(np.random.default_rng(s))
        body = robot.develop(genome)
        if body.size == size and body.hinge_count >= min_hinges:
            return genome
    raise ValueError(f"size: no random genome of {size} modules with {min_hinges} hinges found")


def bench_sim(*, repeats: int = 3, duration: float | None = None) -> dict[str, object]:
    """Seconds per evaluation, raw ``mj_step(nstep)`` against the full evaluation, per preset."""
    genome = bench_robot()
    body = robot.develop(genome)
    params = robot.parameters(genome)
    out: dict[str, object] = {
        "robot": {"modules": body.size, "hinges": body.hinge_count, "mujoco": mujoco.__version__},
        "repeats": repeats,
    }
    for name, preset in PRESETS.items():
        if duration is not None:
            preset = preset.with_duration(duration)
        sim = simulator_for(body, preset)
        model, data = sim.robot.model, sim.data
        raw: list[float] = []
        full: list[float] = []
        for _ in range(repeats):
            started = time.perf_counter()
            mujoco.mj_resetData(model, data)
            data.qpos[:] = sim.robot.start_qpos
            mujoco.mj_step(model, data, preset.steps)
            raw.append(time.perf_counter() - started)
            started = time.perf_counter()
            sim.evaluate(params)
            full.append(time.perf_counter() - started)
        a, b = statistics.median(raw), statistics.median(full)
        out[name] = {
            "integrator": preset.integrator,
            "timestep": preset.timestep,
            "steps": preset.steps,
            "raw_mj_step_seconds": round(a, 4),
            "evaluation_seconds": round(b, 4),
            "ratio_evaluation_to_raw": round(b / a, 4),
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


def bench_learn(*, seed: int = 0, budget: int = 30) -> dict[str, object]:
    """Optimizer time against simulation time for one robot's learning run (``fast``)."""
    from worker.learning import LearningSettings, learn

    genome = learn_robot(seed=seed)
    body = robot.develop(genome)
    sim = simulator_for(body, PRESETS["fast"])
    settings = LearningSettings(budget=budget)
    result = learn(
        lambda x: sim.evaluate(x).fitness, robot.parameters(genome), settings=settings, seed=seed
    )
    ratio = result.optimizer_seconds / result.simulation_seconds
    return {
        "robot": {"modules": body.size, "hinges": body.hinge_count, "parameters": sim.dimension},
        "preset": "fast",
        "samples": budget,
        "n_candidates": settings.n_candidates,
        "simulation_seconds": round(result.simulation_seconds, 3),
        "optimizer_seconds": round(result.optimizer_seconds, 3),
        "optimizer_ms_per_sample": round(1000 * result.optimizer_seconds / budget, 2),
        "ratio_optimizer_to_simulation": round(ratio, 4),
        "goal": 0.05,
        "first_sample": result.samples[0].fitness,
        "best": result.best_fitness,
    }


def bench_fidelity(*, robots: int = 100, seed: int = 0) -> dict[str, object]:
    from robofarm.fidelity import measure

    return measure(robots=robots, seed=seed)


def bench_diversity(*, seed: int = 0) -> dict[str, object]:
    from coordinator.diversity import bench_diversity as run

    return dict(run(seed=seed))
