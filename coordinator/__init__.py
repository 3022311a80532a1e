"""The evolutionary loop as a service component: config, ask/tell, selection, diversity,
dispatch to Ray, and the runner that claims, drives and resumes runs from the database.

The names below are imported on first use (PEP 562), as in ``robofarm.worker``: a command
that needs one module of the coordinator (its errors, the run config) must not load the
evolution, zss and the rest with it. ``coordinator.runner`` needs the database layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from robofarm.lazy import lazy_exports

if TYPE_CHECKING:
    from robofarm.coordinator.config import ConfigError, MutationConfig, RunConfig, build_config
    from robofarm.coordinator.diversity import mean_pairwise_distance, tree_edit_distance
    from robofarm.coordinator.evolution import (
        Evolution,
        EvolutionState,
        GenerationSummary,
        Individual,
    )
    from robofarm.coordinator.paper_ted import (
        diversity_paper,
        mean_paper_distance,
        paper_tree_edit_distance,
    )
    from robofarm.coordinator.population_diversity import Diversity, population_diversity

_HOMES = {
    **dict.fromkeys(("ConfigError", "MutationConfig", "RunConfig", "build_config"), "config"),
    **dict.fromkeys(("mean_pairwise_distance", "tree_edit_distance"), "diversity"),
    **dict.fromkeys(
        ("Evolution", "EvolutionState", "GenerationSummary", "Individual"), "evolution"
    ),
    **dict.fromkeys(
        ("diversity_paper", "mean_paper_distance", "paper_tree_edit_distance"), "paper_ted"
    ),
    **dict.fromkeys(("Diversity", "population_diversity"), "population_diversity"),
}

__all__ = [
    "ConfigError",
    "Diversity",
    "Evolution",
    "EvolutionState",
    "GenerationSummary",
    "Individual",
    "MutationConfig",
    "RunConfig",
    "build_config",
    "diversity_paper",
    "mean_pairwise_distance",
    "mean_paper_distance",
    "paper_tree_edit_distance",
    "population_diversity",
    "tree_edit_distance",
]


__getattr__ = lazy_exports(__name__, _HOMES, globals())
