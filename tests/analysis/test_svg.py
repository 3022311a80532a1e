"""The SVG line charts: valid XML, one polyline per condition, deterministic."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm.analysis import Series, line_chart
from robofarm.analysis.svg import nice_ticks, tick_label

NS = {"svg": "http://www.w3.org/2000/svg"}


def _points(element: ET.Element) -> list[tuple[float, float]]:
    return [
        (float(x), float(y))
        for x, y in (pair.split(",") for pair in element.attrib["points"].split())
    ]


def _series(label: str, y: list[float], spread: float = 0.1) -> Series:
    values = np.asarray(y, dtype=float)
    return Series(
        label=label,
        x=np.arange(values.size, dtype=float),
        y=values,
        low=values - spread,
        high=values + spread,
    )


def test_a_chart_has_a_line_per_series_with_a_point_per_value() -> None:
    text = line_chart(
        [_series("a & b", [0.0, 1.0, 0.5]), _series("<c>", [2.0, 2.5])],
        title="t",
        x_label="generation",
        y_label="m",
    )
    root = ET.fromstring(text.encode())
    groups = root.findall("svg:g[@class='series']", NS)
    assert [g.attrib["data-label"] for g in groups] == ["a & b", "<c>"]
    lines = [g.find("svg:polyline", NS) for g in groups]
    assert [len(_points(line)) for line in lines if line is not None] == [3, 2]
    assert len(root.findall(".//svg:polygon[@class='band']", NS)) == 2
    legend = [t.text for t in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "a & b" in legend and "<c>" in legend


def test_single_values_and_missing_intervals_are_drawn_without_failing() -> None:
    lone = Series(
        label="one run",
        x=np.array([0.0]),
        y=np.array([3.0]),
        low=np.array([math.nan]),
        high=np.array([math.nan]),
    )
    empty = Series(
        label="nothing",
        x=np.array([0.0]),
        y=np.array([math.nan]),
        low=np.array([math.nan]),
        high=np.array([math.nan]),
    )
    root = ET.fromstring(line_chart([lone, empty], title="t", x_label="x", y_label="y"))
    assert len(root.findall("svg:g[@class='series']", NS)) == 1
    assert root.find(".//svg:circle", NS) is not None
    assert root.find(".//svg:polygon", NS) is None
    assert any("(no data yet)" in (t.text or "") for t in root.iter(f"{{{NS['svg']}}}text"))


def test_mismatched_series_are_refused() -> None:
    with pytest.raises(ValueError, match=r"^low: must have the shape of x"):
        Series(label="a", x=np.zeros(3), y=np.zeros(3), low=np.zeros(2), high=np.zeros(3))


@given(
    st.lists(
        st.lists(st.floats(min_value=-1e7, max_value=1e7), min_size=1, max_size=12),
        min_size=1,
        max_size=9,
    ),
    st.floats(min_value=0, max_value=1e5),
)
def test_every_coordinate_lies_inside_the_picture(ys: list[list[float]], spread: float) -> None:
    text = line_chart(
        [_series(f"c{i}", y, spread) for i, y in enumerate(ys)],
        title="t",
        x_label="x",
        y_label="y",
    )
    root = ET.fromstring(text)
    width, height = float(root.attrib["width"]), float(root.attrib["height"])
    shapes = root.findall(".//svg:polyline", NS) + root.findall(".//svg:polygon", NS)
    assert len(root.findall(".//svg:polyline", NS)) == len(ys)
    for shape in shapes:
        for x, y in _points(shape):
            assert 0 <= x <= width and 0 <= y <= height
    assert text == line_chart(
        [_series(f"c{i}", y, spread) for i, y in enumerate(ys)],
        title="t",
        x_label="x",
        y_label="y",
    )


@given(
    st.floats(min_value=-1e9, max_value=1e9),
    st.floats(min_value=0, max_value=1e9),
    st.integers(min_value=4, max_value=10),  # the charts ask for 6
)
def test_ticks_are_few_round_and_inside_the_domain(low: float, span: float, count: int) -> None:
    lo, hi, ticks = nice_ticks(low, low + span, count=count)
    assert lo <= low and hi >= low + span
    # Steps are 1, 2 or 5 times a power of ten, at most 2.5 times (span / (count - 1)).
    assert max(1, math.floor((count - 1) / 2.5)) <= len(ticks) <= count + 1
    slack = 1e-6 * (hi - lo)  # far below a pixel
    assert all(lo - slack <= t <= hi + slack for t in ticks)
    assert ticks == sorted(ticks)


def test_tick_labels() -> None:
    assert tick_label(1_000_000, 200_000) == "1,000,000"
    assert tick_label(0.30000000000000004, 0.1) == "0.3"
    assert tick_label(-0.0000001, 0.5) == "0.0"
    assert tick_label(25, 5) == "25"
