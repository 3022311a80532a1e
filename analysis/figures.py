"""The report's figures: the paper's curves, one line and 95 % band per condition.

The paper plots the best fitness found so far (the goal is one good robot, whenever it
appeared) and the population's mean tree edit distance, each over generations and over
function evaluations. These are the same four, so a reproduction can be laid beside it,
with diversity drawn twice: robofarm's zss distance and the paper's own top-down distance,
the one its figures show (the two are not proportional, so neither stands in for the other).

Drawn with matplotlib and written by ``plots.figure_bytes``, like the paper's four panels
and the budget figure, so that every figure of a report has one look and one way to the
file, and the same database gives byte-identical SVG.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from matplotlib.figure import Figure as MplFigure
from matplotlib.ticker import MaxNLocator, StrMethodFormatter

from robofarm.analysis.compare import Axis
from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import FloatArray
from robofarm.analysis.plots import figure_bytes
from robofarm.analysis.stats import Band, over_evaluations, over_generations

__all__ = [
    "FIGURES",
    "PALETTE",
    "Figure",
    "bands",
    "line_chart",
    "render",
    "series_gid",
    "shared_generations",
]

PALETTE: Final = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
"""Okabe and Ito's colours, told apart with any colour vision; dashes take over past 7."""
_DASHES: Final = ("solid", (0, (6, 3)), (0, (2, 3)), (0, (8, 3, 2, 3)))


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


def series_gid(index: int) -> str:
    """The SVG id of the ``index``-th condition's line (matplotlib writes an artist's gid
    as its group's id), so that a reader of the file can find each curve."""
    return f"series-{index}"


def line_chart(
    bands: Sequence[Band],
    *,
    title: str,
    x_label: str,
    y_label: str,
    gids: Sequence[str] | None = None,
) -> MplFigure:
    """``bands`` as lines over their shaded intervals, in the order given, with a legend
    below the axes (condition labels are long). Only finite means are drawn, and an
    interval only where both bounds are finite (a single run has none); a curve of one
    point is a dot, and a condition with no value yet stays in the legend, saying so.
    ``gids`` name the lines in the SVG (default ``series_gid`` of each index), so that a
    chart whose series mean different things (best, mean) can be read by name."""
    if gids is not None and len(gids) != len(bands):
        raise ValueError(f"gids: one per band, got {len(gids)} for {len(bands)}")
    figure = MplFigure(figsize=(7.6, 4.6 + 0.2 * len(bands)), layout="constrained")
    ax = figure.subplots()
    drawn = False
    for index, band in enumerate(bands):
        colour = PALETTE[index % len(PALETTE)]
        dashes = _DASHES[(index // len(PALETTE)) % len(_DASHES)]
        finite = np.isfinite(band.mean)
        banded = finite & np.isfinite(band.low) & np.isfinite(band.high)
        if banded.any():
            ax.fill_between(
                band.x, band.low, band.high, where=banded, color=colour, alpha=0.18, linewidth=0
            )
        ax.plot(
            band.x[finite],
            band.mean[finite],
            color=colour,
            linestyle=dashes,
            linewidth=1.8,
            marker="o" if int(finite.sum()) == 1 else "",
            markersize=4,
            label=band.label if finite.any() else f"{band.label} (no data yet)",
            gid=series_gid(index) if gids is None else gids[index],
        )
        drawn = drawn or bool(finite.any())
    if not drawn:
        ax.text(0.5, 0.5, "no data yet", transform=ax.transAxes, ha="center", color="0.47")
    # Generations and evaluations are counts: whole ticks, thousands separated (1,000,000),
    # and no margin that would start the axis at a negative count.
    ax.margins(x=0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.xaxis.set_major_formatter(StrMethodFormatter("{x:,.0f}"))
    ax.set_title(title, fontsize=11, fontweight="bold")
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.grid(True, color="0.9", linewidth=0.8)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        figure.legend(handles, labels, loc="outside lower left", ncols=1, frameon=False)
    return figure


def render(conditions: Sequence[Condition], figure: Figure, *, grid: FloatArray) -> str:
    """The SVG text of ``figure``."""
    x_label = figure.x_label
    if figure.axis == "generation":
        end = shared_generations(conditions)
        if any(run.last_generation > end for c in conditions for run in c.runs):
            x_label += f" (up to {end:,}, the last every condition reaches)"
    chart = line_chart(
        bands(conditions, figure, grid=grid),
        title=figure.title,
        x_label=x_label,
        y_label=figure.y_label,
    )
    return figure_bytes(chart, "svg").decode()
