"""``robofarm bench learn``: the learner's own time against the simulation it steers.

The goal is optimizer time <= 5 % of simulation time per sample under ``paper`` physics,
at the paper's 30 samples and at the post-hoc phase's 500. ``bench_learn`` measures it on
a real robot; ``bench_optimizer`` isolates the
optimizer on a free synthetic objective (``python -m robofarm.bench.learn`` prints the
per-dimension table that ``worker.learning``'s docstring quotes).
"""

from __future__ import annotations

import numbers
import time

import numpy as np

from robofarm import robot
from robofarm.worker.learning import LearningSettings, learn
from robofarm.worker.presets import get_preset
from robofarm.worker.simulation import Simulator, simulator_for

__all__ = [
    "GOAL",
    "SAMPLES",
    "bench_learn",
    "bench_optimizer",
    "benchmark_objective",
    "learn_robot",
]


def learn_robot(*, pairs: int = 10, seed: int = 0) -> robot.Genome:
    """The first random genome (from ``seed`` on) with ``pairs`` distinct hinges."""
    settings = robot.RandomGenomeSettings(hinge_probability=0.8)
    for s in range(seed, seed + 10_000):
        genome = robot.random_genome(np.random.default_rng(s), settings)
        if len(robot.hinges(genome)) == pairs:
            return genome
    raise ValueError(f"pairs: no random genome with {pairs} distinct hinges found")


SAMPLES = (30, 500)
"""The runs' sizes: the paper's budget and the post-hoc phase's."""
GOAL = 0.05
"""The learner's CPU time at most this share of the simulation's, per sample, under ``paper``."""


def bench_learn(
    *,
    seed: int = 0,
    samples: tuple[int, ...] = SAMPLES,
    preset: str = "paper",
    duration: float | None = None,
) -> dict[str, object]:
    """Optimizer time against simulation time, one learning run of the bench robot per size.

    The goal (optimizer <= 5 % of simulation) is stated for the ``paper`` physics, whose
    30-s trials are what the paper's robots paid for each sample, and at 500 samples as
    at 30: the post-hoc phase and the budget study learn with 500.  Both wall seconds
    (what ``learn`` records) and CPU seconds of this process are given; the goal is
    judged on CPU seconds, since on a shared machine the wall clock mostly measures the
    neighbours.  ``duration`` shortens the trials (the tests' smallest size).
    """
    genome = learn_robot(seed=seed)
    body = robot.develop(genome)
    physics = get_preset(preset)
    sim = simulator_for(body, physics if duration is None else physics.with_duration(duration))
    runs = [_learning_run(genome, sim, budget=budget, seed=seed) for budget in samples]
    settings = LearningSettings()
    return {
        "robot": {"modules": body.size, "hinges": body.hinge_count, "parameters": sim.dimension},
        "preset": preset,
        "duration_s": sim.preset.duration,
        "learning": {
            "n_warmup": settings.n_warmup,
            "n_starts": settings.n_starts,
            "n_steps": settings.n_steps,
        },
        "runs": runs,
        "goal": {
            "goal": GOAL,
            "judged_on": "cpu_ratio_optimizer_to_simulation of every run",
            "met": all(run["goal_met"] for run in runs),
        },
    }


def _learning_run(
    genome: robot.Genome, sim: Simulator, *, budget: int, seed: int
) -> dict[str, object]:
    """One learning run of ``budget`` samples: the per-sample and per-suggestion times."""
    simulation_cpu = 0.0

    def objective(x: np.ndarray) -> float:
        nonlocal simulation_cpu
        started = time.process_time()
        fitness = sim.evaluate(x).fitness
        simulation_cpu += time.process_time() - started
        return fitness

    started = time.process_time()
    result = learn(
        objective, robot.parameters(genome), settings=LearningSettings(budget=budget), seed=seed
    )
    optimizer_cpu = time.process_time() - started - simulation_cpu
    suggestions = max(budget - 1, 1)
    cpu_ratio = optimizer_cpu / simulation_cpu
    # Per evaluation, x0 included (it needs no suggestion), for both: the ratio is the share.
    return {
        "samples": budget,
        "optimizer_seconds_per_suggestion": round(result.optimizer_seconds / suggestions, 4),
        "optimizer_seconds_per_sample": round(result.optimizer_seconds / budget, 4),
        "simulation_seconds_per_sample": round(result.simulation_seconds / budget, 4),
        "ratio_optimizer_to_simulation": round(
            result.optimizer_seconds / result.simulation_seconds, 4
        ),
        "cpu_optimizer_seconds_per_suggestion": round(optimizer_cpu / suggestions, 4),
        "cpu_optimizer_seconds_per_sample": round(optimizer_cpu / budget, 4),
        "cpu_simulation_seconds_per_sample": round(simulation_cpu / budget, 4),
        "cpu_ratio_optimizer_to_simulation": round(cpu_ratio, 4),
        "goal_met": cpu_ratio <= GOAL,
        "first_sample": result.samples[0].fitness,
        "best": result.best_fitness,
    }


def benchmark_objective(x: np.ndarray) -> float:
    """Smooth, multimodal, non-negative and essentially free to evaluate."""
    return float(np.mean(1.0 + np.sin(3.0 * np.pi * x) * np.cos(2.0 * np.pi * x**2)))


def bench_optimizer(
    dims: int = 20,
    budget: int = 30,
    seed: int = 0,
    *,
    settings: LearningSettings | None = None,
) -> dict[str, float]:
    """Optimiser overhead of one learning run, isolated from any simulation cost.

    The objective is negligible, so ``optimizer_seconds`` is what ``learn`` adds on top
    of the physics; compare ``optimizer_seconds_per_sample`` with the simulation's cost.
    Per sample means per evaluation, x0 included, as the simulation is counted.
    """
    if isinstance(dims, bool) or not isinstance(dims, numbers.Integral):
        raise ValueError(f"dims must be an int >= 1, got {dims!r}")
    if dims < 1:
        raise ValueError(f"dims must be >= 1, got {dims!r}")
    dims = int(dims)
    chosen = LearningSettings(budget=budget) if settings is None else settings
    x0 = np.random.default_rng(seed).random(dims)
    result = learn(benchmark_objective, x0, settings=chosen, seed=seed)
    return {
        "dims": float(dims),
        "budget": float(chosen.budget),
        "optimizer_seconds": result.optimizer_seconds,
        "optimizer_seconds_per_sample": result.optimizer_seconds / chosen.budget,
    }


if __name__ == "__main__":
    for parameters in (2, 6, 12, 20):
        per_sample = min(
            bench_optimizer(dims=parameters, seed=repeat)["optimizer_seconds_per_sample"]
            for repeat in range(3)
        )
        print(f"parameters={parameters:>3}  {per_sample * 1e3:6.2f} ms/sample")
