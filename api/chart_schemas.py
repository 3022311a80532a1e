"""The names of the charts the API draws: path parameters, so an unknown one is a 422.

They are ``analysis.charts``' names, spelled again here because the API must not import
that module (and matplotlib with it) when it starts; a test keeps the two lists equal.
"""

from __future__ import annotations

from enum import StrEnum


class RunChart(StrEnum):
    """A run's charts: fitness over generations or over function evaluations, diversity."""

    fitness_generations = "fitness-generations"
    fitness_evaluations = "fitness-evaluations"
    diversity = "diversity"


class RobotChart(StrEnum):
    """A robot's charts: its lineage's fitness by generation, its learning curve."""

    lineage = "lineage"
    learning = "learning"


class StudyChart(StrEnum):
    """A study's charts: best so far and the paper's diversity, over either axis."""

    fitness_generation = "fitness-generation"
    fitness_evaluations = "fitness-evaluations"
    diversity_generation = "diversity-generation"
    diversity_evaluations = "diversity-evaluations"
