"""The paper's figure, drawn with matplotlib: four panels, as its figures 4 and 5.

Best fitness so far over generations and over function evaluations (top), the paper's
diversity (top-down tree edit distance) over both (bottom); each condition's mean with a
band of one standard deviation (the paper's, ``band="std"``) or its 95 % t-interval
(``"ci"``). Best-so-far only changes when a better robot is found, so it is drawn as steps,
not as lines that would invent values between generations. Axes start at 0, so that
curves of different conditions are compared by height, not by a zoomed-in offset. Each
condition runs to its own end (without learning a run goes 30 times as many generations
for the same budget); the last point every condition reaches, where the tests are made,
is marked, and each curve's end value is written beside it, the axes widened to the
right and up where the label would otherwise run over their frame.

Written as PDF (for a paper), PNG (for a screen) and SVG (for the web), all from one
``matplotlib.figure.Figure`` (no pyplot, no global state), with their timestamps left out
so the same database gives the same files.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Annotation

from robofarm.analysis.compare import Axis, common_end
from robofarm.analysis.conditions import Condition, format_value
from robofarm.analysis.load import FloatArray
from robofarm.analysis.stats import Band, evaluation_grid, over_evaluations, over_generations

__all__ = [
    "BANDS",
    "PANELS",
    "PLOT_FILES",
    "BandKind",
    "Panel",
    "figure_bytes",
    "paper_figure",
    "plot_files",
]

BandKind = Literal["std", "ci"]
BANDS: Final[tuple[BandKind, ...]] = ("std", "ci")
PLOT_FILES: Final = ("figure.pdf", "figure.png", "figure.svg")


@dataclass(frozen=True, slots=True, kw_only=True)
class Panel:
    metric: str
    axis: Axis
    title: str
    y_label: str
    steps: bool


PANELS: Final = (
    Panel(
        metric="best_so_far",
        axis="generation",
        title="Performance over generations",
        y_label="best fitness so far (m)",
        steps=True,
    ),
    Panel(
        metric="best_so_far",
        axis="evaluations",
        title="Performance over function evaluations",
        y_label="best fitness so far (m)",
        steps=True,
    ),
    Panel(
        metric="diversity_paper",
        axis="generation",
        title="Diversity over generations",
        y_label="mean tree edit distance (paper)",
        steps=False,
    ),
    Panel(
        metric="diversity_paper",
        axis="evaluations",
        title="Diversity over function evaluations",
        y_label="mean tree edit distance (paper)",
        steps=False,
    ),
)
"""The paper's four panels, in reading order (2 x 2)."""


def readable_label(condition: Condition) -> str:
    """``elitist, learning 30`` rather than ``survivor_selection=elitist, ...``: the two
    keys of the paper in its words, any other key as ``key value``."""
    if not condition.keys:
        return "all runs"
    parts = []
    for key, value in zip(condition.keys, condition.values, strict=True):
        if key == "survivor_selection":
            parts.append(format_value(value))
        elif key == "learning_budget":
            parts.append("no learning" if value == 1 else f"learning {format_value(value)}")
        else:
            parts.append(f"{key.replace('_', ' ')} {format_value(value)}")
    return ", ".join(parts)


def _band(condition: Condition, panel: Panel) -> Band:
    if panel.axis == "generation":
        return over_generations(condition, panel.metric)
    return over_evaluations(condition, panel.metric, grid=evaluation_grid(condition.runs))


def _spread(band: Band, kind: BandKind) -> tuple[FloatArray, FloatArray]:
    if kind == "ci":
        return band.low, band.high
    spread = np.nan_to_num(band.std)
    return band.mean - spread, band.mean + spread


def _draw(
    ax: Axes, conditions: Sequence[Condition], panel: Panel, kind: BandKind
) -> list[Annotation]:
    """The panel's curves and bands; the labels written beside the curves' ends and the
    common end's, which ``_keep_inside`` fits into the axes once the layout is known."""
    colours = mpl.color_sequences["tab10"]
    labels: list[Annotation] = []
    for index, condition in enumerate(conditions):
        band = _band(condition, panel)
        keep = np.isfinite(band.mean)
        if not keep.any():
            continue
        x, mean = band.x[keep], band.mean[keep]
        low, high = (values[keep] for values in _spread(band, kind))
        colour = colours[index % len(colours)]
        step: Literal["post"] | None = "post" if panel.steps else None
        if step is not None:
            ax.step(x, mean, where="post", color=colour, label=readable_label(condition))
        else:
            ax.plot(x, mean, color=colour, label=readable_label(condition))
        ax.fill_between(x, low, high, color=colour, alpha=0.2, linewidth=0, step=step)
        end_label = ax.annotate(
            f"{mean[-1]:.3g}",
            (float(x[-1]), float(mean[-1])),
            xytext=(3, 0),
            textcoords="offset points",
            color=colour,
            fontsize=7,
            va="center",
        )
        labels.append(end_label)
    runs = [run for condition in conditions for run in condition.runs]
    end = common_end(runs, panel.metric, panel.axis)
    if math.isfinite(end) and end > 0:
        ax.axvline(end, color="0.4", linestyle="--", linewidth=0.8)
        common = ax.annotate(
            "common end",
            (end, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -10),
            textcoords="offset points",
            fontsize=7,
            color="0.3",
        )
        labels.append(common)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_title(panel.title, fontsize=10)
    ax.set_xlabel("generation" if panel.axis == "generation" else "function evaluations")
    ax.set_ylabel(panel.y_label)
    ax.grid(True, linewidth=0.3)
    return labels


_PAD_POINTS: Final = 2.0


def _keep_inside(figure: Figure, labels: dict[Axes, list[Annotation]]) -> None:
    """Widen each axes to the right and up until the labels beside the curves' ends (and
    the common end's) lie inside it: the last value of the longest curve sits at the right
    edge and the highest at the top, where a label would otherwise run over the frame,
    into the next panel. A label is measured in pixels but placed in data, so the limit
    that brings it in is solved for, with the layout redone after each widening (tick
    labels may change the axes' size). The floor stays at 0: a label hanging below it
    (a value of 0) is lifted instead."""
    FigureCanvasAgg(figure)  # measured as drawn: by Agg, which also draws the PNG
    for _ in range(4):
        figure.draw_without_rendering()
        changed = False
        pad = _PAD_POINTS * figure.dpi / 72.0
        for ax, texts in labels.items():
            box = ax.get_window_extent()
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            right, top = x1, y1
            for text in texts:
                extent = text.get_window_extent()
                anchor_x = float(ax.transData.transform((text.xy[0], y0))[0])
                reach = extent.x1 - anchor_x
                if extent.x1 > box.x1 - pad and box.width - pad - reach > 0:
                    share = (anchor_x - box.x0) / (box.width - pad - reach)
                    right = max(right, x0 + (x1 - x0) * share)
                if text.xycoords != "data":
                    continue  # the common end hangs from the top of the axes
                anchor_y = float(ax.transData.transform(text.xy)[1])
                rise = extent.y1 - anchor_y
                if extent.y1 > box.y1 - pad and box.height - pad - rise > 0:
                    share = (anchor_y - box.y0) / (box.height - pad - rise)
                    top = max(top, y0 + (y1 - y0) * share)
                if extent.y0 < box.y0 + pad:
                    dx, dy = text.xyann
                    lift = (box.y0 + pad - extent.y0) * 72.0 / figure.dpi
                    text.xyann = (dx, dy + lift)
                    changed = True
            if right > x1 or top > y1:
                ax.set_xlim(x0, right)
                ax.set_ylim(y0, top)
                changed = True
        if not changed:
            return


def paper_figure(conditions: Sequence[Condition], *, band: BandKind = "std") -> Figure:
    """The four panels for ``conditions``, one legend for all."""
    if band not in BANDS:
        raise ValueError(f"band: must be one of {', '.join(BANDS)}, got {band!r}")
    if not conditions:
        raise ValueError("conditions: need at least one condition")
    figure = Figure(figsize=(11, 8), layout="constrained")
    axes = figure.subplots(2, 2)
    written = {
        ax: _draw(ax, conditions, panel, band) for ax, panel in zip(axes.flat, PANELS, strict=True)
    }
    handles, labels = axes.flat[0].get_legend_handles_labels()
    spread = "± one standard deviation" if band == "std" else "95 % confidence interval"
    figure.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4))
    figure.suptitle(f"Mean of each condition's runs, {spread}", fontsize=11)
    _keep_inside(figure, written)
    return figure


_METADATA: Final[dict[str, dict[str, str | None]]] = {
    "pdf": {"CreationDate": None, "ModDate": None},
    "png": {"Software": None},
    "svg": {"Date": None},
}
"""Per format, the metadata matplotlib would fill with the time or its version: left out,
so that a file changes only when its data does."""


def figure_bytes(figure: Figure, format: str) -> bytes:
    """``figure`` as a ``pdf``, ``png`` or ``svg`` file, byte-identical for the same figure:
    every figure of the report and of ``robofarm budget-report`` is written here. The SVG's
    ids come from a fixed salt instead of a random one, and its text stays text
    (``svg.fonttype`` none), so that a label can be searched and the file stays small."""
    if format not in _METADATA:
        raise ValueError(f"format: must be one of {', '.join(_METADATA)}, got {format!r}")
    buffer = io.BytesIO()
    with mpl.rc_context({"svg.hashsalt": "robofarm", "svg.fonttype": "none"}):
        figure.savefig(buffer, format=format, metadata=_METADATA[format], dpi=150)
    return buffer.getvalue()


def plot_files(conditions: Sequence[Condition], *, band: BandKind = "std") -> dict[str, bytes]:
    """``figure.pdf``, ``figure.png`` and ``figure.svg``: the same figure, byte-identical
    for the same data (``figure_bytes``)."""
    figure = paper_figure(conditions, band=band)
    return {name: figure_bytes(figure, name.rsplit(".", 1)[1]) for name in PLOT_FILES}
