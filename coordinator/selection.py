"""Parent and survivor selection, as pure functions of fitness lists and generators."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def tournament(fitness: Sequence[float], size: int, rng: np.random.Generator) -> int:
    """Index of the winner of one tournament of ``size`` drawn with replacement.

    Ties go to the contestant drawn first, so the result is a function of the draw alone.
    """
    if not fitness:
        raise ValueError("fitness: cannot select from an empty population")
    return winner(fitness, contestants(len(fitness), size, rng))


def contestants(population: int, size: int, rng: np.random.Generator) -> tuple[int, ...]:
    """The draw of one tournament: ``size`` indices into a population, with replacement.
    It does not depend on fitness, so it can be drawn once and judged again later."""
    if size < 1:
        raise ValueError(f"size: must be at least 1, got {size}")
    return tuple(int(c) for c in rng.integers(population, size=size))


def winner(fitness: Sequence[float], drawn: Sequence[int]) -> int:
    """The fittest of ``drawn``; ties go to the one drawn first."""
    best = drawn[0]
    for c in drawn[1:]:
        if fitness[c] > fitness[best]:
            best = c
    return best


def elitist(
    parents: Sequence[float], offspring: Sequence[float], size: int
) -> list[tuple[bool, int]]:
    """The best ``size`` of parents and offspring, as (is_offspring, index), best first.

    Ties go to parents, then to the lower index: a stable sort over parents-then-offspring.
    """
    pool = [(False, i, f) for i, f in enumerate(parents)] + [
        (True, i, f) for i, f in enumerate(offspring)
    ]
    pool.sort(key=lambda item: -item[2])
    return [(is_child, i) for is_child, i, _ in pool[:size]]


def generational(offspring: Sequence[float], size: int) -> list[tuple[bool, int]]:
    """Offspring replace the population; with more offspring than places, the best survive."""
    if len(offspring) < size:
        raise ValueError(f"offspring: need at least {size}, got {len(offspring)}")
    order = sorted(range(len(offspring)), key=lambda i: -offspring[i])
    return [(True, i) for i in order[:size]]
