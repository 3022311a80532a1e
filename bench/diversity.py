"""``robofarm bench diversity``: both stored diversity measures, timed.

zss's tree edit distance (``coordinator.diversity``'s exact fast path, timed against the
zss library on the same random population and checked pair by pair against it) and, as
under ``paper``, the paper's top-down distance (``coordinator.paper_ted``) on 200 random
genomes with its ratio to zss.
"""

from __future__ import annotations

import time

import numpy as np
import zss

from robofarm import robot
from robofarm.coordinator.diversity import (
    LabelledTree,
    mean_pairwise_distance,
    pairwise_distance_matrix,
    random_tree,
    to_zss,
)
from robofarm.coordinator.paper_ted import diversity_paper

__all__ = ["bench", "bench_diversity", "bench_paper_diversity"]


def bench(*, seed: int = 0) -> dict[str, object]:
    """Both stored measures: zss (timed against the zss library) and, under ``paper``, the
    paper's top-down distance on 200 random genomes with its ratio to zss."""
    return {**bench_diversity(seed=seed), "paper": bench_paper_diversity(seed=seed)}


def bench_diversity(population: int = 200, nodes: int = 20, seed: int = 0) -> dict[str, float]:
    """Time the exact fast path against zss on the same random distinct population.

    zss is timed on at most 500 random pairs and extrapolated, so the benchmark stays short;
    those pairs are also checked for exact agreement, so a fast-but-wrong result cannot
    produce a flattering number."""
    rng = np.random.default_rng(seed)
    low = max(1, (3 * nodes) // 4)
    trees: dict[LabelledTree, None] = {}
    attempts = 0
    while len(trees) < population and attempts < 100 * population:
        trees[random_tree(rng, int(rng.integers(low, nodes + 1)))] = None
        attempts += 1
    pop = list(trees)
    pairs = len(pop) * (len(pop) - 1) // 2

    start = time.perf_counter()
    mean = mean_pairwise_distance(pop)
    seconds_fast = time.perf_counter() - start

    matrix = pairwise_distance_matrix(pop)
    sample = min(500, pairs)
    zss_trees = [to_zss(t) for t in pop]
    chosen: list[tuple[int, int]] = []
    while len(chosen) < sample:
        i, j = (int(v) for v in rng.integers(len(pop), size=2))
        if i != j:
            chosen.append((i, j))
    start = time.perf_counter()
    reference = [zss.simple_distance(zss_trees[i], zss_trees[j]) for i, j in chosen]
    seconds_zss = time.perf_counter() - start
    for (i, j), ref in zip(chosen, reference, strict=True):
        if matrix[i, j] != ref:
            raise RuntimeError(f"fast distance {matrix[i, j]} != zss {ref} for pair {i},{j}")
    return {
        "population": float(len(pop)),
        "pairs": float(pairs),
        "seconds_fast": seconds_fast,
        "seconds_zss_sample_extrapolated": seconds_zss / max(sample, 1) * pairs,
        "mean_distance": mean,
    }


def bench_paper_diversity(population: int = 200, seed: int = 0) -> dict[str, float]:
    """Time the paper distance on ``population`` random genomes (seeds ``seed + 1`` on), the
    trees it meets in a run's first generation, and give zss's mean on the same genomes
    beside it, as the runner stores both."""
    genomes = [robot.random_genome(np.random.default_rng(seed + 1 + i)) for i in range(population)]
    start = time.perf_counter()
    mean = diversity_paper(genomes)
    seconds = time.perf_counter() - start
    zss_mean = mean_pairwise_distance([robot.labelled_tree(g) for g in genomes])
    return {
        "population": float(population),
        "pairs": float(population * (population - 1) // 2),
        "seconds_paper": seconds,
        "mean_paper_distance": mean,
        "mean_zss_distance": zss_mean,
        "paper_over_zss": mean / zss_mean if zss_mean else float("nan"),
    }
