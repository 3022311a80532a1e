"""The report's line charts (matplotlib objects and the SVG they are written as): a line
and a band per condition, the labels as text, nothing drawn outside, the same bytes."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.collections import FillBetweenPolyCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from robofarm.analysis.figures import line_chart, series_gid
from robofarm.analysis.plots import figure_bytes
from robofarm.analysis.stats import Band

SVG = "{http://www.w3.org/2000/svg}"


def _band(label: str, y: list[float], spread: float = 0.1) -> Band:
    values = np.asarray(y, dtype=float)
    return Band(
        label=label,
        metric="best_so_far",
        x=np.arange(values.size, dtype=float),
        mean=values,
        std=np.full(values.size, spread),
        low=values - spread,
        high=values + spread,
        n=np.full(values.size, 2, dtype=np.int64),
    )


def _curves(figure: Figure) -> list[Line2D]:
    return [line for line in figure.axes[0].get_lines() if line.get_gid()]


def _fills(figure: Figure) -> list[PolyCollection]:
    fills = (FillBetweenPolyCollection, PolyCollection)
    return [c for c in figure.axes[0].collections if isinstance(c, fills)]


def _texts(svg: bytes) -> list[str]:
    return ["".join(t.itertext()) for t in ET.fromstring(svg).iter(f"{SVG}text")]


def _points(svg: bytes) -> list[int]:
    """Vertices of each condition's line in the SVG, in order (matplotlib writes a line
    as one path, its gid as the id of the group around it; a marker is defined beside it)."""
    root = ET.fromstring(svg)
    counts = []
    for index in range(100):
        group = root.find(f".//{SVG}g[@id='{series_gid(index)}']")
        if group is None:
            break
        (path,) = group.findall(f"{SVG}path")
        counts.append(sum(path.attrib["d"].count(c) for c in "ML"))
    return counts


def test_a_chart_has_a_line_per_series_with_a_point_per_value() -> None:
    figure = line_chart(
        [_band("a & b", [0.0, 1.0, 0.5]), _band("<c>", [2.0, 2.5])],
        title="the title",
        x_label="generation",
        y_label="m",
    )
    curves = _curves(figure)
    assert [line.get_label() for line in curves] == ["a & b", "<c>"]
    assert [np.size(line.get_xdata()) for line in curves] == [3, 2]
    assert len(_fills(figure)) == 2
    ax = figure.axes[0]
    assert (ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) == ("the title", "generation", "m")
    assert [t.get_text() for t in figure.legends[0].get_texts()] == ["a & b", "<c>"]
    svg = figure_bytes(figure, "svg")
    assert ET.fromstring(svg).tag == f"{SVG}svg"  # well-formed: the & and < escaped
    assert {"the title", "generation", "m", "a & b", "<c>"} <= set(_texts(svg))
    assert _points(svg) == [3, 2]


def test_single_values_and_missing_intervals_are_drawn_without_failing() -> None:
    lone = _band("one run", [3.0])
    lone = dataclasses.replace(lone, low=np.array([math.nan]), high=np.array([math.nan]))
    empty = _band("nothing", [math.nan])
    figure = line_chart([lone, empty], title="t", x_label="x", y_label="y")
    first, second = _curves(figure)
    assert first.get_marker() == "o" and np.size(first.get_xdata()) == 1
    assert np.size(second.get_xdata()) == 0
    assert _fills(figure) == []  # no interval anywhere
    legend = [t.get_text() for t in figure.legends[0].get_texts()]
    assert legend == ["one run", "nothing (no data yet)"]
    nothing = line_chart([empty], title="t", x_label="x", y_label="y")
    assert "no data yet" in [t.get_text() for t in nothing.axes[0].texts]
    assert "nothing (no data yet)" in _texts(figure_bytes(nothing, "svg"))


def test_counts_are_whole_ticks_with_thousands_separators() -> None:
    band = _band("a", [1.0, 2.0, 3.0])
    band = dataclasses.replace(band, x=np.array([0.0, 500_000.0, 1_000_000.0]))
    figure = line_chart([band], title="t", x_label="evaluations", y_label="y")
    figure.draw_without_rendering()
    labels = [t.get_text() for t in figure.axes[0].get_xticklabels()]
    assert "1,000,000" in labels
    assert all("." not in label and "e" not in label for label in labels)


@settings(max_examples=20, deadline=None)
@given(
    st.lists(
        st.lists(st.floats(min_value=-1e7, max_value=1e7), min_size=1, max_size=12),
        min_size=1,
        max_size=9,
    ),
    st.floats(min_value=0, max_value=1e5),
)
def test_everything_drawn_lies_inside_the_axes_and_repeats(
    ys: list[list[float]], spread: float
) -> None:
    def chart() -> Figure:
        return line_chart(
            [_band(f"c{i}", y, spread) for i, y in enumerate(ys)],
            title="t",
            x_label="x",
            y_label="y",
        )

    figure = chart()
    ax = figure.axes[0]
    curves = _curves(figure)
    assert len(curves) == len(ys)
    (x_lo, x_hi), (y_lo, y_hi) = ax.get_xlim(), ax.get_ylim()
    shapes = [np.asarray(line.get_xydata(), dtype=float) for line in curves]
    shapes += [
        np.asarray(path.vertices, dtype=float)
        for fill in _fills(figure)
        for path in fill.get_paths()
    ]
    for points in shapes:
        assert np.all((x_lo <= points[:, 0]) & (points[:, 0] <= x_hi))
        assert np.all((y_lo <= points[:, 1]) & (points[:, 1] <= y_hi))
    svg = figure_bytes(figure, "svg")
    assert _points(svg) == [len(y) for y in ys]
    assert figure_bytes(chart(), "svg") == svg
