"""The report's figures: the paper's curves, one line and 95 % band per condition.

The paper plots the best fitness found so far (the goal is one good robot, whenever it
appeared) and the population's mean tree edit distance, each over generations and over
function evaluations. These are the same four, so a reproduction can be laid beside it,
with diversity drawn twice: robofarm's zss distance and the paper's own top-down distance,
the one its figures show (the two are not proportional, so neither stands in for the other).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from robofarm.analysis.compare import Axis
from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import FloatArray
from robofarm.analysis.stats import Band, over_evaluations, over_generations
from robofarm.analysis.svg import Series, line_chart

__all__ = ["FIGURES", "Figure", "bands", "render", "shared_generations"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Figure:
    """What one SVG file shows."""

    filename: str
    metric: str
    axis: Axis
    title: str
    y_label: str

    @property
    def x_label(self) -> str:
        if self.axis == "generation":
            return "generation"
        return "function evaluations (learning samples, initial population included)"


FIGURES: Final = (
    Figure(
        filename="fitness_generations.svg",
        metric="best_so_far",
        axis="generation",
        title="Best fitness so far over generations (mean, 95 % CI over runs)",
        y_label="best fitness so far (m)",
    ),
    Figure(
        filename="fitness_evaluations.svg",
        metric="best_so_far",
        axis="evaluations",
        title="Best fitness so far over function evaluations (mean, 95 % CI over runs)",
        y_label="best fitness so far (m)",
    ),
    Figure(
        filename="diversity_generations.svg",
        metric="diversity",
        axis="generation",
        title="Diversity, zss TED, over generations (mean, 95 % CI over runs)",
        y_label="mean pairwise tree edit distance (zss)",
    ),
    Figure(
        filename="diversity_evaluations.svg",
        metric="diversity",
        axis="evaluations",
        title="Diversity, zss TED, over function evaluations (mean, 95 % CI over runs)",
        y_label="mean pairwise tree edit distance (zss)",
    ),
    Figure(
        filename="diversity_paper_generations.svg",
        metric="diversity_paper",
        axis="generation",
        title="Diversity, paper's TED, over generations (mean, 95 % CI over runs)",
        y_label="mean pairwise top-down TED (paper)",
    ),
    Figure(
        filename="diversity_paper_evaluations.svg",
        metric="diversity_paper",
        axis="evaluations",
        title="Diversity, paper's TED, over function evaluations (mean, 95 % CI over runs)",
        y_label="mean pairwise top-down TED (paper)",
    ),
)


def shared_generations(conditions: Sequence[Condition]) -> int:
    """The last generation every condition reaches (with some run)."""
    return min(max(run.last_generation for run in c.runs) for c in conditions)


def bands(conditions: Sequence[Condition], figure: Figure, *, grid: FloatArray) -> list[Band]:
    """Each condition's curve for ``figure``. Over evaluations on the shared ``grid``;
    over generations only as far as every condition goes, as the paper's figures end at
    generation 166: a condition without learning runs 30 times as many generations for
    the same budget, and drawn in full it would squeeze the others into the first few
    pixels (``generations.csv`` has the rest)."""
    if figure.axis == "evaluations":
        return [over_evaluations(c, figure.metric, grid=grid) for c in conditions]
    end = shared_generations(conditions)
    return [over_generations(c, figure.metric).until(end) for c in conditions]


def render(conditions: Sequence[Condition], figure: Figure, *, grid: FloatArray) -> str:
    """The SVG text of ``figure``."""
    series = [
        Series(label=band.label, x=band.x, y=band.mean, low=band.low, high=band.high)
        for band in bands(conditions, figure, grid=grid)
    ]
    x_label = figure.x_label
    if figure.axis == "generation":
        end = shared_generations(conditions)
        if any(run.last_generation > end for c in conditions for run in c.runs):
            x_label += f" (up to {end:,}, the last every condition reaches)"
    return line_chart(series, title=figure.title, x_label=x_label, y_label=figure.y_label)
