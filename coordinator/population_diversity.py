"""The diversity a run stores for every generation: both tree edit distances at once.

``zss`` (unit-cost Zhang-Shasha, children in slot order; ``coordinator.diversity``) is the
measure robofarm has always reported; ``paper`` (the paper's top-down distance, children in
the paper's order; ``coordinator.paper_ted``) is the one the paper's figures report, and
the two differ by a factor (~1.3 on random genomes) that changes as a run evolves, so
neither can be derived from the other afterwards. Both are computed on the genome trees,
never on built bodies, so modules that could not be built count.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from robofarm import robot
from robofarm.coordinator.diversity import mean_pairwise_distance
from robofarm.coordinator.paper_ted import diversity_paper

__all__ = ["Diversity", "population_diversity"]


@dataclass(frozen=True, slots=True)
class Diversity:
    """Mean pairwise distances of one population under the two measures."""

    zss: float
    paper: float


def population_diversity(genomes: Sequence[robot.Genome]) -> Diversity:
    trees = [robot.labelled_tree(g) for g in genomes]
    return Diversity(zss=mean_pairwise_distance(trees), paper=diversity_paper(genomes))
