"""The evolutionary loop as a service component: config, ask/tell, selection, diversity,
dispatch to Ray, and the runner that claims, drives and resumes runs from the database.

``coordinator.runner`` is imported on demand (it needs the database layer); the pure parts
below have no such dependency.
"""

from robofarm.coordinator.config import ConfigError, MutationConfig, RunConfig, build_config
from robofarm.coordinator.diversity import mean_pairwise_distance, tree_edit_distance
from robofarm.coordinator.evolution import Evolution, EvolutionState, GenerationSummary, Individual
from robofarm.coordinator.paper_ted import (
    diversity_paper,
    mean_paper_distance,
    paper_tree_edit_distance,
)
from robofarm.coordinator.population_diversity import Diversity, population_diversity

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
