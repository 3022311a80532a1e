"""``robofarm evaluate``: one robot, one trial or a learning run, reported for people or JSON."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from tqdm import tqdm

from robofarm import robot
from robofarm.worker.learnable import learn_built
from robofarm.worker.learning import LearningResult, LearningSettings, Sample
from robofarm.worker.presets import PhysicsPreset
from robofarm.worker.simulation import simulator_for


def evaluate_command(
    genome: robot.Genome,
    *,
    preset: PhysicsPreset,
    learn: int = 1,
    seed: int = 0,
    progress: bool = True,
    params: tuple[float, ...] | None = None,
) -> dict[str, object]:
    """``params`` replace the genome's own parameters (the single trial, or where learning
    starts), so a robot's learned controller can be re-run under another preset."""
    body = robot.develop(genome)
    sim = simulator_for(body, preset)
    x0 = robot.parameters(genome) if params is None else params
    unstable = 0
    zeroed: list[str | None] = []
    displacements: list[float] = []
    bar = tqdm(
        total=learn, desc="samples", unit="sim", disable=not progress or learn == 1, leave=False
    )

    def objective(params: np.ndarray) -> float:
        nonlocal unstable
        result = sim.evaluate(params)
        unstable += result.unstable
        zeroed.append(result.zeroed_by)
        displacements.append(result.displacement)
        bar.update(1)
        bar.set_postfix(last=f"{result.fitness:.3f}")
        return result.fitness

    try:
        if body.hinge_count == 0:
            # Nothing to control, so nothing to learn: the passive body's one trial, as
            # fitness, and no learning samples (a run records it as docs/schema.md says).
            outcome = _passive(objective, x0)
        else:
            outcome = learn_built(
                objective, x0, robot=sim.robot, settings=LearningSettings(budget=learn), seed=seed
            )
    finally:
        bar.close()
    curve = [s.fitness for s in outcome.samples]
    best_so_far = np.maximum.accumulate(curve).tolist() if curve else []
    report: dict[str, object] = {
        "preset": preset.name,
        "terrain": preset.terrain,
        "duration_s": preset.duration,
        "modules": body.size,
        "hinges": body.hinge_count,
        "genome_modules": robot.genome_size(genome),
        "unbuilt": [
            {"path": u.path, "reason": u.reason, "taken_by": u.taken_by} for u in body.unbuilt
        ],
        "parameters": len(x0),
        "samples": len(curve),
        "fitness": outcome.best_fitness,
        "best_params": list(outcome.best_params),
        "sample_fitness": curve,
        "sample_displacement": displacements,
        "sample_zeroed_by": zeroed,
        "displacement": displacements[curve.index(outcome.best_fitness)] if curve else 0.0,
        "zeroed_by": zeroed[curve.index(outcome.best_fitness)] if curve else None,
        "unstable_samples": unstable,
        "simulation_seconds": round(outcome.simulation_seconds, 4),
        "optimizer_seconds": round(outcome.optimizer_seconds, 4),
    }
    lines = [
        f"robot: {body.size} modules, {body.hinge_count} hinges, {len(x0)} parameters",
        f"preset: {preset.name} ({preset.integrator}, {preset.timestep * 1000:g} ms, "
        f"{preset.duration:g} s)",
    ]
    if body.unbuilt:
        lines.insert(1, f"note: {robot.describe_unbuilt(body.unbuilt)}")
    if body.hinge_count == 0:
        asked = f" (--learn {learn} ignored)" if learn > 1 else ""
        lines.append(
            f"no hinges built: the passive body cannot move, fitness 0 as in a run, nothing "
            f"to learn{asked}"
        )
    if len(curve) > 1:
        lines.append("sample  fitness   best so far")
        rows = enumerate(zip(curve, best_so_far, strict=True))
        lines += [f"{i:6d}  {f:8.4f}  {b:8.4f}" for i, (f, b) in rows]
    if unstable:
        lines.append(f"unstable samples (scored 0): {unstable}")
    rules = {rule: zeroed.count(rule) for rule in ("outliers", "fall") if rule in zeroed}
    if rules and len(curve) == 1:
        rule = {"outliers": "outlier", "fall": "fall"}[next(iter(rules))]
        lines.append(
            f"zeroed by the paper's {rule} rule (forward displacement {displacements[0]:.4f} m)"
        )
    elif rules:
        lines.append(
            "samples zeroed by the paper's rules: "
            + ", ".join(f"{rule} {n}" for rule, n in rules.items())
        )
    lines.append(f"fitness: {outcome.best_fitness:.4f} m")
    report["text"] = "\n".join(lines)
    return report


def _passive(objective: Callable[[np.ndarray], float], x0: tuple[float, ...]) -> LearningResult:
    """One trial with the genome's own parameters, as a learning outcome of one sample."""
    started = time.perf_counter()
    fitness = objective(np.asarray(x0, dtype=np.float64))
    return LearningResult(
        best_fitness=fitness,
        best_params=tuple(x0),
        samples=(Sample(params=tuple(x0), fitness=fitness),),
        simulation_seconds=time.perf_counter() - started,
        optimizer_seconds=0.0,
    )
