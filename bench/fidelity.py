"""``robofarm bench fidelity``: how well a cheap preset ranks robots the way ``paper`` does.

A 30-s trial is chaotic, so ``paper`` is compared with itself under a 1 mm shift of the start;
that correlation is the floor a cheaper preset must reach. Robots are random genomes and
mutants of them with random controller parameters, the population evolution actually sees.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.stats import spearmanr

from robofarm import robot
from robofarm.worker.presets import PAPER, PhysicsPreset, get_preset
from robofarm.worker.simulation import simulator_for

SHIFT = 0.001


def offsets(realisations: int) -> list[float]:
    """Start offsets of the realisations: 0, +1 mm, -1 mm, +2 mm, -2 mm, ..."""
    out = [0.0]
    step = 1
    while len(out) < realisations:
        out.append(step * SHIFT)
        if len(out) < realisations:
            out.append(-step * SHIFT)
        step += 1
    return out


@dataclass(frozen=True, slots=True)
class _Job:
    genome_json: str
    params: tuple[float, ...]
    preset: PhysicsPreset
    offset: float


def sample_robots(count: int, seed: int) -> list[tuple[robot.Genome, tuple[float, ...]]]:
    """Half random genomes, half mutants of them (1-5 mutations), each with random params."""
    rng = np.random.default_rng(seed)
    out: list[tuple[robot.Genome, tuple[float, ...]]] = []
    while len(out) < count:
        genome = robot.random_genome(rng)
        if len(out) % 2 == 1:
            for _ in range(int(rng.integers(1, 6))):
                genome = robot.mutate(genome, rng)
        pairs = len(robot.hinges(genome))
        if pairs == 0:
            continue
        out.append((genome, tuple(float(v) for v in rng.random(2 * pairs))))
    return out


def _run(job: _Job) -> tuple[float, float]:
    genome = robot.loads(job.genome_json)
    sim = simulator_for(robot.develop(genome), job.preset)
    result = sim.evaluate(job.params, start_offset=job.offset)
    return result.fitness, result.seconds


def measure(
    *,
    robots: int = 60,
    seed: int = 0,
    candidates: tuple[PhysicsPreset, ...] | None = None,
    processes: int = 2,
    duration: float | None = None,
    realisations: int = 1,
) -> dict[str, object]:
    """rho(candidate, paper), rho(paper, paper shifted 1 mm) and each candidate's speed-up.

    With ``realisations`` K > 1 every preset also runs from K start offsets (0, +1 mm,
    -1 mm, +2 mm, ...), and the report adds the averages: the floor as the mean rho over
    all pairs of ``paper`` realisations, a candidate's rho as the mean over all its
    realisations against all of ``paper``'s. One realisation's rho moves by about 0.1
    with the offset alone at 100 robots, so the averages are what to choose presets by.
    """
    if robots < 3:
        raise ValueError(f"robots: need at least 3 for a rank correlation, got {robots}")
    if realisations < 1:
        raise ValueError(f"realisations: must be >= 1, got {realisations}")
    chosen = candidates or (get_preset("fast"),)
    paper = PAPER if duration is None else PAPER.with_duration(duration)
    chosen = tuple(c if duration is None else c.with_duration(duration) for c in chosen)
    sample = sample_robots(robots, seed)
    extra = offsets(realisations)[1:]
    jobs: list[_Job] = []
    for genome, params in sample:
        text = robot.dumps(genome)
        jobs.append(_Job(text, params, paper, 0.0))
        jobs.append(_Job(text, params, paper, SHIFT))
        jobs.extend(_Job(text, params, c, 0.0) for c in chosen)
        # Further realisations (paper's +1 mm is already the floor's second run).
        jobs.extend(_Job(text, params, paper, o) for o in extra[1:])
        jobs.extend(_Job(text, params, c, o) for c in chosen for o in extra)
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=processes) as pool:
        results = list(pool.map(_run, jobs, chunksize=1))
    wall = time.perf_counter() - started
    per = 2 + len(chosen) + max(0, len(extra) - 1) + len(chosen) * len(extra)
    fit = np.array([r[0] for r in results]).reshape(robots, per)
    sec = np.array([r[1] for r in results]).reshape(robots, per)
    floor = float(spearmanr(fit[:, 0], fit[:, 1]).statistic)
    report: dict[str, object] = {
        "robots": robots,
        "seed": seed,
        "duration_s": paper.duration,
        "rho_paper_vs_paper_shifted_1mm": round(floor, 4),
        "paper_seconds_per_evaluation": round(float(sec[:, 0].mean()), 4),
        "wall_seconds": round(wall, 1),
    }
    rows = []
    for i, c in enumerate(chosen):
        rho = float(spearmanr(fit[:, 0], fit[:, 2 + i]).statistic)
        rows.append(
            {
                "preset": c.name,
                "integrator": c.integrator,
                "timestep": c.timestep,
                "iterations": c.iterations,
                "cone": c.cone,
                "rho_vs_paper": round(rho, 4),
                "seconds_per_evaluation": round(float(sec[:, 2 + i].mean()), 4),
                "speedup": round(float(sec[:, 0].sum() / sec[:, 2 + i].sum()), 2),
                "meets_floor": rho >= floor,
            }
        )
    if realisations > 1:
        base = 2 + len(chosen)
        papers = [fit[:, 0], fit[:, 1]] + [fit[:, base + k] for k in range(len(extra) - 1)]
        pairs = [(i, j) for i in range(len(papers)) for j in range(i + 1, len(papers))]
        mean_floor = float(np.mean([spearmanr(papers[i], papers[j]).statistic for i, j in pairs]))
        report["realisations"] = realisations
        report["mean_rho_paper_vs_paper"] = round(mean_floor, 4)
        first = base + len(extra) - 1
        for n, row in enumerate(rows):
            runs = [fit[:, 2 + n]] + [fit[:, first + n * len(extra) + k] for k in range(len(extra))]
            mean_rho = float(np.mean([spearmanr(r, q).statistic for r in runs for q in papers]))
            row["mean_rho_vs_paper"] = round(mean_rho, 4)
            row["meets_mean_floor"] = mean_rho >= mean_floor
    report["candidates"] = rows
    return report
