"""The dashboard's charts: a run's progress, a robot's lineage and learning curve, and a
study's conditions, drawn by matplotlib on the server and served by the API as SVG.

Every figure of the project is drawn by matplotlib, so the page shows these files instead
of drawing curves of its own. They go through ``figures.line_chart`` and
``plots.figure_bytes`` like the report's figures: one look, and the same rows give the
same bytes (a poll that finds nothing new gets the very same file). Each line is a
``<g id=...>`` named after its series (``best``, ``mean``, ``series-0``...), so a reader
of the file, the browser tests among them, can tell which series are drawn.

The API imports this module inside its chart routes only: matplotlib is not loaded by
``robofarm serve`` until a chart is asked for.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from robofarm import db
from robofarm.analysis.figures import line_chart, series_gid
from robofarm.analysis.plots import figure_bytes
from robofarm.analysis.stats import Band

__all__ = [
    "ROBOT_CHARTS",
    "RUN_CHARTS",
    "STUDY_CHARTS",
    "Ancestor",
    "Series",
    "chart_svg",
    "learning_chart",
    "lineage_chart",
    "run_chart",
    "study_chart",
]

RUN_CHARTS: Final = ("fitness-generations", "fitness-evaluations", "diversity")
"""A run's charts, as the API names them (``/runs/{id}/charts/{name}.svg``)."""
ROBOT_CHARTS: Final = ("lineage", "learning")
"""A robot's charts (``/runs/{id}/robots/{robot_id}/charts/{name}.svg``)."""
STUDY_CHARTS: Final = (
    "fitness-generation",
    "fitness-evaluations",
    "diversity-generation",
    "diversity-evaluations",
)
"""A study's charts (``/studies/{id}/charts/{name}.svg``): ``analysis.live``'s curves."""

FITNESS: Final = "fitness (m forward)"

_DRAWING: Final = threading.Lock()
"""One chart drawn at a time: the API's routes run in threads, and ``figure_bytes`` sets
matplotlib's global rc parameters (the SVG's hash salt) for its call, so two charts drawn
at once could each end the other's setting and write random ids, breaking byte-identity."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Series:
    """One line: its SVG id, its legend label, and its points; ``low`` and ``high``, when
    given, are a shaded interval around it. ``None`` is a point without a value (not
    drawn), as the database stores a generation's missing diversity."""

    gid: str
    label: str
    x: Sequence[float]
    y: Sequence[float | None]
    low: Sequence[float | None] | None = None
    high: Sequence[float | None] | None = None


@dataclass(frozen=True, slots=True)
class Ancestor:
    """A robot of a lineage: which, when it was born, how far it went (``None``: pending)."""

    robot_id: int
    generation: int
    fitness: float | None


def _values(values: Sequence[float | None] | None, size: int) -> np.ndarray[Any, Any]:
    if values is None:
        return np.full(size, np.nan)
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def _band(series: Series) -> Band:
    size = len(series.x)
    if len(series.y) != size:
        raise ValueError(f"{series.gid}: {size} x values but {len(series.y)} y values")
    return Band(
        label=series.label,
        metric=series.gid,
        x=np.array(series.x, dtype=float),
        mean=_values(series.y, size),
        std=np.full(size, np.nan),
        low=_values(series.low, size),
        high=_values(series.high, size),
        n=np.ones(size, dtype=np.int64),
    )


def chart_svg(series: Sequence[Series], *, title: str, x_label: str, y_label: str) -> bytes:
    """``series`` drawn by ``figures.line_chart`` as an SVG file, byte-identical for the
    same points (``plots.figure_bytes``)."""
    with _DRAWING:
        figure = line_chart(
            [_band(s) for s in series],
            title=title,
            x_label=x_label,
            y_label=y_label,
            gids=[s.gid for s in series],
        )
        return figure_bytes(figure, "svg")


def run_chart(name: str, stats: Sequence[db.GenerationStatsRow]) -> bytes:
    """The run chart ``name`` (one of ``RUN_CHARTS``) of its generations' statistics: best,
    mean (with ± one standard deviation shaded) and best so far over generations or over
    function evaluations, or both diversity measures over generations."""
    if name == "diversity":
        x = [float(s.generation) for s in stats]
        # Two measures of the same populations: zss (Zhang-Shasha, unit costs) and the
        # paper's top-down distance; generations written before the second was stored
        # have only the first.
        return chart_svg(
            [
                Series(
                    gid="diversity",
                    label="tree edit distance (zss)",
                    x=x,
                    y=[s.diversity for s in stats],
                ),
                Series(
                    gid="diversity_paper",
                    label="paper's top-down TED",
                    x=x,
                    y=[s.diversity_paper for s in stats],
                ),
            ],
            title="Diversity over generations",
            x_label="generation",
            y_label="mean pairwise TED",
        )
    if name == "fitness-generations":
        x, x_label, over = [float(s.generation) for s in stats], "generation", "generations"
    elif name == "fitness-evaluations":
        x, x_label = [float(s.evaluations) for s in stats], "function evaluations"
        over = "function evaluations"
    else:
        raise ValueError(f"name: must be one of {', '.join(RUN_CHARTS)}, got {name!r}")
    return chart_svg(
        [
            Series(gid="best", label="best", x=x, y=[s.best for s in stats]),
            Series(
                gid="mean",
                label="mean (± std shaded)",
                x=x,
                y=[s.mean for s in stats],
                low=[s.mean - s.std for s in stats],
                high=[s.mean + s.std for s in stats],
            ),
            Series(gid="best_so_far", label="best so far", x=x, y=[s.best_so_far for s in stats]),
        ],
        title=f"Fitness over {over}",
        x_label=x_label,
        y_label=FITNESS,
    )


def lineage_chart(robot: Ancestor, ancestors: Sequence[Ancestor]) -> bytes:
    """The fitness of ``robot``'s ``ancestors`` (nearest first, as the API lists them) by
    the generation each was born in, oldest first, ending at the robot itself, which is
    also marked alone as its own series."""
    line = [a for a in [*reversed(ancestors), robot] if a.fitness is not None]
    return chart_svg(
        [
            Series(
                gid="lineage",
                label="ancestors",
                x=[float(a.generation) for a in line],
                y=[a.fitness for a in line],
            ),
            Series(
                gid="robot",
                label=f"robot {robot.robot_id}",
                x=[float(robot.generation)],
                y=[robot.fitness],
            ),
        ],
        title=f"Lineage of robot {robot.robot_id}",
        x_label="generation born",
        y_label=FITNESS,
    )


def learning_chart(samples: Sequence[tuple[int, float, float]]) -> bytes:
    """A robot's learning curve: each sample's fitness (``idx``, ``fitness``,
    ``best_so_far``) in the order the learner tried them, and the best so far."""
    x = [float(idx) for idx, _, _ in samples]
    return chart_svg(
        [
            Series(gid="sample", label="sample", x=x, y=[f for _, f, _ in samples]),
            Series(gid="best_so_far", label="best so far", x=x, y=[b for _, _, b in samples]),
        ],
        title="Learning curve",
        x_label="sample",
        y_label=FITNESS,
    )


_STUDY: Final = {
    "fitness": ("best_so_far", "best fitness so far (m)", "Best so far"),
    "diversity": ("diversity_paper", "mean pairwise TED (paper)", "Diversity (paper's TED)"),
}


def study_chart(name: str, curves: Mapping[str, Any]) -> bytes:
    """The study chart ``name`` (one of ``STUDY_CHARTS``) of ``live.study_curves``' answer:
    each condition's mean with its spread shaded, in design order (``series-0``, ...); a
    condition without a completed generation stays in the legend, saying so."""
    if name not in STUDY_CHARTS:
        raise ValueError(f"name: must be one of {', '.join(STUDY_CHARTS)}, got {name!r}")
    panel, axis = name.split("-")
    metric, y_label, what = _STUDY[panel]
    series: list[Series] = []
    for index, condition in enumerate(curves["conditions"]):
        curve = condition.get("curves", {}).get(metric, {}).get(axis)
        series.append(
            Series(
                gid=series_gid(index),
                label=str(condition["label"]),
                x=[] if curve is None else curve["x"],
                y=[] if curve is None else curve["mean"],
                low=None if curve is None else curve["low"],
                high=None if curve is None else curve["high"],
            )
        )
    spread = "± std" if curves["spread"] == "std" else "95 % CI"
    over = "generations" if axis == "generation" else "function evaluations"
    return chart_svg(
        series,
        title=f"{what} over {over} (mean, {spread})",
        x_label="generation" if axis == "generation" else "function evaluations",
        y_label=y_label,
    )
