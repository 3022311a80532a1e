"""Learning only the controller parameters of hinges that were built.

A genome may hold hinges the builder skipped (their cell was taken, or the body was full).
They drive nothing, so the paper learns only the (amplitude, phase) pairs of built hinges
(``E/main.py:175-181``) and leaves the others as inherited; a robot whose hinges were all
skipped is not simulated at all (``:183-194``). Genomes, samples and learned parameters keep
the full vector, so they stay the genome's own and replay as they are.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robofarm.worker.learning import LearningResult, LearningSettings, Objective, Sample, learn
from robofarm.worker.model import RobotModel


def learnable_pairs(robot: RobotModel) -> tuple[int, ...]:
    return tuple(sorted({int(i) for i in robot.hinge_param}))


def learn_built(
    objective: Objective,
    x0: Sequence[float],
    *,
    robot: RobotModel,
    settings: LearningSettings,
    seed: int,
) -> LearningResult:
    """``learn`` over the built hinges' pairs; samples and the best carry full vectors."""
    full = tuple(float(v) for v in x0)
    pairs = learnable_pairs(robot)
    if len(pairs) * 2 == len(full):
        return learn(objective, full, settings=settings, seed=seed)

    def expand(sub: Sequence[float] | np.ndarray) -> tuple[float, ...]:
        out = list(full)
        for k, pair in enumerate(pairs):
            out[2 * pair], out[2 * pair + 1] = float(sub[2 * k]), float(sub[2 * k + 1])
        return tuple(out)

    start = tuple(v for pair in pairs for v in full[2 * pair : 2 * pair + 2])
    result = learn(
        lambda sub: objective(np.array(expand(sub))), start, settings=settings, seed=seed
    )
    return LearningResult(
        best_fitness=result.best_fitness,
        best_params=expand(result.best_params),
        samples=tuple(Sample(expand(s.params), s.fitness) for s in result.samples),
        simulation_seconds=result.simulation_seconds,
        optimizer_seconds=result.optimizer_seconds,
    )
