"""The paper's four-panel figure (matplotlib objects and their extents as drawn, not
pixels) and its three files."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import FillBetweenPolyCollection, PolyCollection
from matplotlib.transforms import Bbox

from robofarm.analysis import RunData, group_conditions
from robofarm.analysis.plots import PANELS, paper_figure, plot_files, readable_label
from tests.analysis.conftest import make_run


def _runs() -> list[RunData]:
    """Learning 30: 3 generations; no learning: 5 (its own, longer end)."""
    runs = []
    for seed in (1, 2):
        runs.append(
            dataclasses.replace(
                make_run(
                    seed,
                    {"survivor_selection": "elitist", "learning_budget": 30},
                    best_so_far=(1.0, 2.0 * seed, 3.0 * seed),
                    evaluations=(60.0, 120.0, 180.0),
                ),
                seed=seed,
            )
        )
        runs.append(
            dataclasses.replace(
                make_run(
                    10 + seed,
                    {"survivor_selection": "elitist", "learning_budget": 1},
                    best_so_far=(0.5, 0.5, 1.0, 1.5, 1.5 + seed),
                    evaluations=(2.0, 4.0, 6.0, 8.0, 10.0),
                ),
                seed=seed,
            )
        )
    return runs


def test_four_panels_of_steps_from_zero_to_each_conditions_own_end() -> None:
    conditions = group_conditions(_runs())
    assert [readable_label(c) for c in conditions] == ["no learning", "learning 30"]
    figure = paper_figure(conditions)
    axes = figure.axes
    assert len(axes) == 4 == len(PANELS)
    assert [ax.get_title() for ax in axes] == [panel.title for panel in PANELS]
    performance = axes[0]
    curves = [line for line in performance.get_lines() if line.get_label()[0] != "_"]
    assert [line.get_label() for line in curves] == ["no learning", "learning 30"]
    assert all(line.get_drawstyle() == "steps-post" for line in curves)
    no_learning, learning = curves
    assert list(np.asarray(no_learning.get_xdata())) == [0, 1, 2, 3, 4]  # its own end
    assert list(np.asarray(learning.get_xdata())) == [0, 1, 2]
    assert list(np.asarray(learning.get_ydata())) == [1.0, 3.0, 4.5]  # means of 2 seeds
    for ax in axes:
        assert ax.get_xlim()[0] == 0 and ax.get_ylim()[0] == 0
    # the common end (generation 2) is marked; each curve's end value is written
    marks = [line for line in performance.get_lines() if line.get_linestyle() == "--"]
    assert [list(np.asarray(line.get_xdata())) for line in marks] == [[2, 2]]
    texts = [text.get_text() for text in performance.texts]
    assert {"common end", "4.5", "3"} <= set(texts)
    assert axes[2].get_lines()[0].get_drawstyle() == "default"  # diversity: plain lines
    assert [t.get_text() for t in figure.legends[0].get_texts()] == ["no learning", "learning 30"]


def _band_heights(figure_band: str) -> float:
    figure = paper_figure(group_conditions(_runs()), band=figure_band)  # type: ignore[arg-type]
    fills = [
        c
        for c in figure.axes[0].collections
        if isinstance(c, (PolyCollection, FillBetweenPolyCollection))
    ]
    vertices = fills[1].get_paths()[0].vertices  # learning 30's band
    return float(vertices[:, 1].max() - vertices[:, 1].min())


def test_the_band_is_the_std_or_the_wider_ci() -> None:
    # learning 30 at generation 2: 3 and 6, mean 4.5, std 2.12; t(1) CI half-width 19.06
    assert _band_heights("std") == pytest.approx(4.5 + 2.1213 - (1.0 - 0.0), abs=1e-3)
    assert _band_heights("ci") > 19
    with pytest.raises(ValueError, match="band: must be one of std, ci"):
        paper_figure(group_conditions(_runs()), band="iqr")  # type: ignore[arg-type]


def test_the_files_are_a_pdf_a_png_and_an_svg_and_repeat_exactly() -> None:
    files = plot_files(group_conditions(_runs()))
    assert sorted(files) == ["figure.pdf", "figure.png", "figure.svg"]
    assert files["figure.pdf"].startswith(b"%PDF-")
    assert files["figure.png"].startswith(b"\x89PNG\r\n\x1a\n")
    root = ET.fromstring(files["figure.svg"])
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert b"learning 30" in files["figure.svg"]  # text kept as text
    assert plot_files(group_conditions(_runs())) == files


def _outside(inner: Bbox, outer: Bbox) -> bool:
    slack = 0.5  # pixels: rounding, not a visible overlap
    return (
        inner.x0 < outer.x0 - slack
        or inner.y0 < outer.y0 - slack
        or inner.x1 > outer.x1 + slack
        or inner.y1 > outer.y1 + slack
    )


@pytest.mark.parametrize("dpi", [100, 150])  # the canvas's and the files'
def test_end_labels_and_every_text_stay_inside(dpi: int) -> None:
    runs = _runs()
    # long end values at the right edge, and a diversity of 0 at the axes' floor
    runs = [
        dataclasses.replace(
            run,
            best_so_far=run.best_so_far * 123_456.789,
            diversity_paper=np.zeros_like(run.diversity_paper),
        )
        for run in runs
    ]
    for conditions in (group_conditions(runs), group_conditions(_runs())):
        figure = paper_figure(conditions)
        figure.set_dpi(dpi)
        canvas = FigureCanvasAgg(figure)
        figure.draw_without_rendering()
        renderer = canvas.get_renderer()
        whole = figure.bbox
        for ax in figure.axes:
            box = ax.get_window_extent(renderer)
            assert ax.texts, "end labels and the common end are written"
            for text in ax.texts:
                extent = text.get_window_extent(renderer)
                assert not _outside(extent, box), (ax.get_title(), text.get_text())
            # all that the axes draw (ticks, their labels, the titles) is in the figure
            tight = ax.get_tightbbox(renderer)
            assert tight is not None and not _outside(tight, whole), ax.get_title()
        # and so is everything else: the title, the legend
        assert not _outside(
            figure.get_tightbbox(renderer).transformed(figure.dpi_scale_trans), whole
        )
