"""``robofarm bench learn-reference``: robofarm's learner against bayes_opt 1.4.3 as the paper
configures it, on the same simulator.

Issue 10 asks that the mean learning gain of 30 samples (best of 30 minus the first
sample, the robot's own parameters) be within 10 % of the paper's optimiser.  Both sides
here tune the same robots (``robofarm genome random --seed 1..N``) on robofarm's own
``Simulator.evaluate``, so only the optimiser differs: robofarm's ``worker.learning``
in this process, and bayes_opt in the reference venv behind ``learnref_server.py``,
which is told every fitness and answers the next point.  The first sample is the same
evaluation for both (the simulation is deterministic), so it is simulated once.

BO is noisy, so every robot learns from several seeds on each side; the comparison is
paired by robot (the robots differ far more than the seeds): the gain ratio's interval
resamples robots, and the per-robot difference gets a t interval.

    robofarm bench learn-reference \
        --reference-python /root/.cache/robofarm-paper-reference/bin/python

Measured (``--robots 20 --bo-seeds 16 --duration 10 --workers 2``, ``fast`` physics of
commit 4af235b, 10-s trials; 320 runs a side, 84 min on the shared 2-core machine): mean
gain robofarm 0.2157 m, bayes_opt 0.2267 m (spread over runs 0.236 both, over robot means
0.202 and 0.209), ratio 0.951 with a 95 % interval over robots of [0.893, 1.015]; the
per-robot difference -0.011 m, 95 % interval [-0.027, 0.005].  With 4 seeds a robot the
ratio had been 0.836 [0.692, 1.000]: seed noise within a robot (0.10 m) is half the
spread between robots, so fewer seeds do not settle a 10 % question.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import IO

import numpy as np
from scipy import stats

from robofarm import robot
from robofarm.worker.learnable import learnable_pairs
from robofarm.worker.learning import LearningSettings, learn
from robofarm.worker.presets import get_preset
from robofarm.worker.simulation import Simulator, simulator_for

__all__ = [
    "DEFAULT_REFERENCE_PYTHON",
    "JobResult",
    "ReferenceServer",
    "Run",
    "compare",
    "reference_learn",
]

DEFAULT_REFERENCE_PYTHON = "/root/.cache/robofarm-paper-reference/bin/python"
SERVER = Path(__file__).with_name("learnref_server.py")
Objective = Callable[[np.ndarray], float]


class ReferenceFailed(RuntimeError):
    """The bayes_opt process died or answered something that is not a suggestion."""


class ReferenceServer:
    """One bayes_opt process (``learnref_server.py``), reused for many learning runs."""

    def __init__(self, *, python: str) -> None:
        if not os.access(python, os.X_OK):
            raise ValueError(f"reference_python: {python!r} is not an executable file")
        self._process = subprocess.Popen(
            [python, "-u", str(SERVER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def __enter__(self) -> ReferenceServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._process.poll() is None:
            with contextlib.suppress(ReferenceFailed):  # already gone: nothing to stop
                self._call({"stop": True}, expect=None)
            self._process.wait(timeout=30)

    def _call(self, message: dict[str, object], *, expect: str | None) -> dict[str, object]:
        stdin: IO[str] | None = self._process.stdin
        stdout: IO[str] | None = self._process.stdout
        if stdin is None or stdout is None:
            raise ReferenceFailed("the bayes_opt process has no pipes")
        try:
            stdin.write(json.dumps(message) + "\n")
            stdin.flush()
        except BrokenPipeError as error:
            raise ReferenceFailed("the bayes_opt process exited") from error
        if expect is None:
            return {}
        line = stdout.readline()
        if not line:
            raise ReferenceFailed(f"the bayes_opt process exited ({self._process.wait()})")
        answer: dict[str, object] = json.loads(line)
        if expect not in answer:
            raise ReferenceFailed(f"bayes_opt answered {line.strip()[:300]}")
        return answer

    def start(self, *, dims: int, random_state: int, numpy_seed: int) -> None:
        start = {"dims": dims, "random_state": random_state, "numpy_seed": numpy_seed}
        self._call({"start": start}, expect="started")

    def tell(self, params: Sequence[float], fitness: float) -> tuple[tuple[float, ...], float]:
        """Register one sample; the next suggestion and bayes_opt's seconds for it."""
        answer = self._call(
            {"tell": {"params": list(params), "fitness": fitness}}, expect="suggest"
        )
        suggestion = answer["suggest"]
        seconds = answer.get("seconds", 0.0)
        if not isinstance(suggestion, list) or not isinstance(seconds, float | int):
            raise ReferenceFailed(f"bayes_opt answered {answer!r}")
        return tuple(float(value) for value in suggestion), float(seconds)


@dataclass(frozen=True)
class Run:
    """One learning run: its first and best fitness and where the time went."""

    first: float
    best: float
    optimizer_seconds: float
    simulation_seconds: float
    zero_samples: int
    """Samples of fitness exactly 0 (the paper's fall and outlier rules zero a trial)."""

    @property
    def gain(self) -> float:
        return self.best - self.first


def reference_learn(
    server: ReferenceServer,
    objective: Objective,
    x0: Sequence[float],
    *,
    first_fitness: float,
    budget: int,
    seed: np.random.SeedSequence,
) -> Run:
    """The paper's learning loop with bayes_opt choosing; x0's fitness is already known."""
    random_state, numpy_seed = (int(word) for word in seed.generate_state(2, dtype=np.uint32))
    server.start(dims=len(x0), random_state=random_state, numpy_seed=numpy_seed)
    params, fitness = tuple(x0), first_fitness
    best = fitness
    zeros = int(fitness == 0.0)
    optimizer_seconds = simulation_seconds = 0.0
    for _ in range(budget - 1):
        params, seconds = server.tell(params, fitness)
        optimizer_seconds += seconds
        began = time.perf_counter()
        fitness = float(objective(np.array(params, dtype=np.float64)))
        simulation_seconds += time.perf_counter() - began
        best = max(best, fitness)
        zeros += fitness == 0.0
    return Run(first_fitness, best, optimizer_seconds, simulation_seconds, zeros)


@dataclass(frozen=True)
class Job:
    robot_seed: int
    bo_seed: int
    preset: str
    duration: float
    budget: int


@dataclass(frozen=True)
class JobResult:
    robot_seed: int
    bo_seed: int
    parameters: int
    robofarm: Run
    bayes_opt: Run


def _fitness(
    sim: Simulator, full: tuple[float, ...], pairs: tuple[int, ...], sub: np.ndarray
) -> float:
    """The trial of the learned sub-vector ``sub`` written into the genome's ``full`` one."""
    params = list(full)
    for k, pair in enumerate(pairs):
        params[2 * pair], params[2 * pair + 1] = float(sub[2 * k]), float(sub[2 * k + 1])
    return sim.evaluate(params).fitness


def _run_jobs(jobs: Sequence[Job], reference_python: str) -> list[JobResult]:
    """Jobs of one worker process, with one bayes_opt process for all of them.

    As the project's task does (``worker.learnable``), only the pairs of hinges that were
    built are learned; the others drive nothing and keep the genome's values.
    """
    out: list[JobResult] = []
    with ReferenceServer(python=reference_python) as server:
        for job in jobs:
            genome = robot.random_genome(np.random.default_rng(job.robot_seed))
            sim = simulator_for(
                robot.develop(genome), get_preset(job.preset).with_duration(job.duration)
            )
            full = robot.parameters(genome)
            pairs = learnable_pairs(sim.robot)
            x0 = tuple(value for pair in pairs for value in full[2 * pair : 2 * pair + 2])
            objective = partial(_fitness, sim, full, pairs)
            ours = learn(
                objective,
                x0,
                settings=LearningSettings(budget=job.budget),
                seed=np.random.SeedSequence([job.robot_seed, job.bo_seed, 0]),
            )
            theirs = reference_learn(
                server,
                objective,
                x0,
                first_fitness=ours.samples[0].fitness,
                budget=job.budget,
                seed=np.random.SeedSequence([job.robot_seed, job.bo_seed, 1]),
            )
            mine = Run(
                ours.samples[0].fitness,
                ours.best_fitness,
                ours.optimizer_seconds,
                ours.simulation_seconds,
                sum(sample.fitness == 0.0 for sample in ours.samples),
            )
            out.append(JobResult(job.robot_seed, job.bo_seed, len(x0), mine, theirs))
            print(
                f"robot {job.robot_seed} seed {job.bo_seed}: gain robofarm {mine.gain:.4f} "
                f"bayes_opt {theirs.gain:.4f}",
                file=sys.stderr,
                flush=True,
            )
    return out


def _summary(gains: np.ndarray, runs: Sequence[Run], budget: int) -> dict[str, float]:
    """``gains`` is robots x seeds."""
    robot_means = gains.mean(axis=1)
    optimizer = sum(run.optimizer_seconds for run in runs)
    simulation = sum(run.simulation_seconds for run in runs)
    return {
        "mean_gain": round(float(gains.mean()), 5),
        "std_gain_over_runs": round(float(gains.std(ddof=1)), 5),
        "std_of_robot_means": round(float(robot_means.std(ddof=1)), 5),
        "sem_over_robots": round(float(robot_means.std(ddof=1) / math.sqrt(len(robot_means))), 5),
        "mean_seed_std_within_robot": round(float(gains.std(axis=1, ddof=1).mean()), 5),
        "mean_best": round(float(np.mean([run.best for run in runs])), 5),
        "zero_fitness_fraction": round(
            sum(run.zero_samples for run in runs) / (len(runs) * budget), 4
        ),
        "optimizer_ms_per_sample": round(1000 * optimizer / (len(runs) * (budget - 1)), 2),
        "simulation_ms_per_sample": round(1000 * simulation / (len(runs) * (budget - 1)), 2),
    }


def _built_hinges(robot_seed: int) -> int:
    body = robot.develop(robot.random_genome(np.random.default_rng(robot_seed)))
    return int(body.hinge_count)


def compare(
    *,
    reference_python: str = DEFAULT_REFERENCE_PYTHON,
    robots: int = 20,
    first_robot: int = 1,
    bo_seeds: int = 3,
    preset: str = "fast",
    duration: float = 30.0,
    budget: int = 30,
    workers: int = 1,
) -> dict[str, object]:
    """Mean learning gain of robofarm and of bayes_opt over the same robots and simulator."""
    for name, value, low in (
        ("robots", robots, 2),
        ("bo_seeds", bo_seeds, 2),
        ("budget", budget, 2),
        ("workers", workers, 1),
    ):
        if value < low:
            raise ValueError(f"{name}: must be at least {low}, got {value}")
    if first_robot < 0:
        raise ValueError(f"first_robot: must be >= 0, got {first_robot}")
    get_preset(preset)
    if not duration > 0.0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    if not os.access(reference_python, os.X_OK):
        raise ValueError(f"reference_python: {reference_python!r} is not an executable file")
    robot_seeds = list(range(first_robot, first_robot + robots))
    hingeless = [s for s in robot_seeds if not _built_hinges(s)]
    jobs = [
        Job(s, k, preset, duration, budget)
        for s in robot_seeds
        if s not in hingeless
        for k in range(bo_seeds)
    ]
    began = time.perf_counter()
    if workers == 1:
        results = _run_jobs(jobs, reference_python)
    else:
        shares = [jobs[index::workers] for index in range(workers)]
        with ProcessPoolExecutor(max_workers=workers) as pool:
            parts = pool.map(_run_jobs, shares, [reference_python] * workers)
            results = [result for part in parts for result in part]
    results.sort(key=lambda r: (r.robot_seed, r.bo_seed))
    learned = sorted({r.robot_seed for r in results})
    ours = np.array([[r.robofarm.gain for r in results if r.robot_seed == s] for s in learned])
    theirs = np.array([[r.bayes_opt.gain for r in results if r.robot_seed == s] for s in learned])
    difference = ours.mean(axis=1) - theirs.mean(axis=1)
    half_width = float(
        stats.t.ppf(0.975, len(learned) - 1) * difference.std(ddof=1) / math.sqrt(len(learned))
    )
    resample = np.random.default_rng(0).integers(0, len(learned), (10_000, len(learned)))
    ratios = ours.mean(axis=1)[resample].mean(axis=1) / theirs.mean(axis=1)[resample].mean(axis=1)
    ratio = float(ours.mean() / theirs.mean())
    return {
        "preset": preset,
        "duration_s": duration,
        "budget": budget,
        "robots": len(learned),
        "robot_seeds": f"{first_robot}..{first_robot + robots - 1}",
        "skipped_without_built_hinges": hingeless,
        "bo_seeds_per_robot": bo_seeds,
        "runs_per_optimiser": len(results),
        "robofarm": _summary(ours, [r.robofarm for r in results], budget),
        "bayes_opt_1_4_3": _summary(theirs, [r.bayes_opt for r in results], budget),
        "gain_ratio_robofarm_to_bayes_opt": round(ratio, 4),
        "gain_ratio_95ci_over_robots": [
            round(float(np.percentile(ratios, 2.5)), 4),
            round(float(np.percentile(ratios, 97.5)), 4),
        ],
        "mean_gain_difference": round(float(difference.mean()), 5),
        "mean_gain_difference_95ci": [
            round(float(difference.mean()) - half_width, 5),
            round(float(difference.mean()) + half_width, 5),
        ],
        "goal": "abs(ratio - 1) <= 0.10",
        "within_10_percent": abs(ratio - 1.0) <= 0.10,
        "wall_seconds": round(time.perf_counter() - began, 1),
        "per_robot": [
            {
                "robot_seed": s,
                "parameters": next(r.parameters for r in results if r.robot_seed == s),
                "first": round(next(r.robofarm.first for r in results if r.robot_seed == s), 5),
                "robofarm_gains": [round(float(g), 5) for g in ours[i]],
                "bayes_opt_gains": [round(float(g), 5) for g in theirs[i]],
            }
            for i, s in enumerate(learned)
        ],
    }
