"""Line charts as SVG text, drawn here: one polyline per condition over a shaded band.

robofarm ships no plotting library, and a figure for a report needs little: axes with
round ticks, one line and band per condition, a legend, a title. Writing the SVG directly
also makes the output a pure function of the numbers (coordinates printed with fixed
decimals, no timestamps, no ids), so the same database gives byte-identical figures and a
report can be diffed or committed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final
from xml.sax.saxutils import escape, quoteattr

import numpy as np
import numpy.typing as npt

from robofarm.analysis.load import FloatArray

__all__ = ["PALETTE", "Series", "line_chart", "nice_ticks", "tick_label"]

PALETTE: Final = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
"""Okabe and Ito's colours, told apart with any colour vision; dashes take over past 7."""
_DASHES: Final = ("", "6 3", "2 3", "8 3 2 3")

_MARGIN_LEFT: Final = 84.0
_MARGIN_RIGHT: Final = 44.0
_MARGIN_TOP: Final = 48.0
_AXIS_SPACE: Final = 58.0
_LEGEND_ROW: Final = 18.0


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Series:
    """One condition's line (``y``) and band (``low`` to ``high``) at ``x``; NaN bounds
    (a single run: no interval) leave the band out there."""

    label: str
    x: FloatArray
    y: FloatArray
    low: FloatArray
    high: FloatArray

    def __post_init__(self) -> None:
        for name in ("y", "low", "high"):
            if np.shape(getattr(self, name)) != np.shape(self.x):
                raise ValueError(f"{name}: must have the shape of x {np.shape(self.x)}")


def _nice_step(raw: float) -> float:
    exponent = math.floor(math.log10(raw))
    base = 10.0**exponent
    for factor in (1.0, 2.0, 5.0, 10.0):
        if raw <= factor * base * (1 + 1e-9):
            return factor * base
    return 10.0 * base


def nice_ticks(
    low: float, high: float, *, count: int = 6, integer: bool = False, pad: float = 0.0
) -> tuple[float, float, list[float]]:
    """A domain covering [``low``, ``high``] widened by ``pad`` of its span on each side,
    and the ticks inside it on multiples of 1, 2 or 5 times a power of ten. A small pad
    keeps a band that dips just below 0 from pushing the axis a whole step down."""
    if not (math.isfinite(low) and math.isfinite(high)) or high < low:
        raise ValueError(f"low, high: need finite low <= high, got {low}, {high}")
    if count < 2:
        raise ValueError(f"count: must be >= 2, got {count}")
    if not 0 <= pad <= 1:
        raise ValueError(f"pad: must lie in [0, 1], got {pad}")
    if high - low <= 1e-12 * max(1.0, abs(low), abs(high)):  # one value: centre it
        half = 1.0 if integer or abs(low) < 1e-6 else abs(low) * 0.1
        low, high = low - half, high + half
    span = high - low
    low, high = low - pad * span, high + pad * span
    step = _nice_step((high - low) / (count - 1))
    if integer:
        step = max(step, 1.0)
    ticks: list[float] = []
    index = math.ceil(low / step - 1e-9)
    while index * step <= high + step * 1e-9:
        ticks.append(index * step + 0.0)
        index += 1
    return low, high, ticks


def tick_label(value: float, step: float) -> str:
    """``value`` with as many decimals as ``step`` needs and thousands separators
    (evaluation counts run to 1,000,000)."""
    decimals = 0 if step >= 1 else min(12, math.ceil(-math.log10(step) - 1e-9))
    return f"{round(value, decimals) + 0.0:,.{decimals}f}"  # + 0.0: never "-0"


def _f(value: float) -> str:
    text = f"{value:.2f}"
    return "0.00" if text == "-0.00" else text


def _segments(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Index ranges [start, end) where ``mask`` is true."""
    out: list[tuple[int, int]] = []
    start: int | None = None
    for index, flag in enumerate(mask):
        if flag and start is None:
            start = index
        elif not flag and start is not None:
            out.append((start, index))
            start = None
    if start is not None:
        out.append((start, len(mask)))
    return out


def line_chart(
    series: Sequence[Series],
    *,
    title: str,
    x_label: str,
    y_label: str,
    width: float = 760.0,
    plot_height: float = 320.0,
    integer_x: bool = True,
) -> str:
    """An SVG document: ``series`` as lines over their bands, in the order given, with a
    legend below the axes (condition labels are long)."""
    if width < 200 or plot_height < 100:
        raise ValueError("width, plot_height: need width >= 200 and plot_height >= 100")
    drawn = [s for s in series if np.isfinite(s.y).any()]
    height = _MARGIN_TOP + plot_height + _AXIS_SPACE + _LEGEND_ROW * len(series) + 12
    left, right = _MARGIN_LEFT, width - _MARGIN_RIGHT
    top, bottom = _MARGIN_TOP, _MARGIN_TOP + plot_height

    xs = [v for s in drawn for v in s.x[np.isfinite(s.y)]]
    ys = [v for s in drawn for a in (s.y, s.low, s.high) for v in a[np.isfinite(a)]]
    x_lo, x_hi, x_ticks = nice_ticks(min(xs, default=0.0), max(xs, default=1.0), integer=integer_x)
    y_lo, y_hi, y_ticks = nice_ticks(min(ys, default=0.0), max(ys, default=1.0), pad=0.04)
    x_step = x_ticks[1] - x_ticks[0] if len(x_ticks) > 1 else 1.0
    y_step = y_ticks[1] - y_ticks[0] if len(y_ticks) > 1 else 1.0

    def px(value: float) -> float:
        return left + (value - x_lo) / (x_hi - x_lo) * (right - left)

    def py(value: float) -> float:
        return bottom - (value - y_lo) / (y_hi - y_lo) * (bottom - top)

    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_f(width)}" height="{_f(height)}" '
        f'viewBox="0 0 {_f(width)} {_f(height)}" font-family="sans-serif" font-size="12">',
        f'<rect x="0" y="0" width="{_f(width)}" height="{_f(height)}" fill="#ffffff"/>',
        f'<text x="{_f(width / 2)}" y="26" text-anchor="middle" font-size="15" '
        f'font-weight="bold">{escape(title)}</text>',
        '<g class="grid" stroke="#e5e5e5" stroke-width="1">',
    ]
    out += [
        f'<line x1="{_f(left)}" y1="{_f(py(t))}" x2="{_f(right)}" y2="{_f(py(t))}"/>'
        for t in y_ticks
    ]
    out.append("</g>")
    out.append('<g class="axes" stroke="#333333" stroke-width="1">')
    out.append(f'<line x1="{_f(left)}" y1="{_f(bottom)}" x2="{_f(right)}" y2="{_f(bottom)}"/>')
    out.append(f'<line x1="{_f(left)}" y1="{_f(top)}" x2="{_f(left)}" y2="{_f(bottom)}"/>')
    out += [
        f'<line x1="{_f(px(t))}" y1="{_f(bottom)}" x2="{_f(px(t))}" y2="{_f(bottom + 5)}"/>'
        for t in x_ticks
    ]
    out += [
        f'<line x1="{_f(left - 5)}" y1="{_f(py(t))}" x2="{_f(left)}" y2="{_f(py(t))}"/>'
        for t in y_ticks
    ]
    out.append("</g>")
    out.append('<g class="ticks" fill="#333333">')
    out += [
        f'<text x="{_f(px(t))}" y="{_f(bottom + 19)}" text-anchor="middle">'
        f"{escape(tick_label(t, x_step))}</text>"
        for t in x_ticks
    ]
    out += [
        f'<text x="{_f(left - 8)}" y="{_f(py(t) + 4)}" text-anchor="end">'
        f"{escape(tick_label(t, y_step))}</text>"
        for t in y_ticks
    ]
    out.append("</g>")
    out.append(
        f'<text x="{_f((left + right) / 2)}" y="{_f(bottom + 40)}" '
        f'text-anchor="middle">{escape(x_label)}</text>'
    )
    y_mid = (top + bottom) / 2
    out.append(
        f'<text x="20" y="{_f(y_mid)}" text-anchor="middle" '
        f'transform="rotate(-90 20 {_f(y_mid)})">{escape(y_label)}</text>'
    )
    if not drawn:
        out.append(
            f'<text x="{_f((left + right) / 2)}" y="{_f(y_mid)}" '
            'text-anchor="middle" fill="#777777">no data yet</text>'
        )

    for index, line in enumerate(series):
        colour = PALETTE[index % len(PALETTE)]
        dash = _DASHES[(index // len(PALETTE)) % len(_DASHES)]
        dash_attr = f' stroke-dasharray="{dash}"' if dash else ""
        label = quoteattr(line.label)
        finite = np.isfinite(line.y)
        if finite.any():
            out.append(f'<g class="series" data-label={label}>')
            banded = finite & np.isfinite(line.low) & np.isfinite(line.high)
            for start, end in _segments(banded):
                upper = [
                    f"{_f(px(x))},{_f(py(h))}"
                    for x, h in zip(line.x[start:end], line.high[start:end], strict=True)
                ]
                lower = [
                    f"{_f(px(x))},{_f(py(lo))}"
                    for x, lo in zip(
                        line.x[start:end][::-1], line.low[start:end][::-1], strict=True
                    )
                ]
                out.append(
                    f'<polygon class="band" points="{" ".join(upper + lower)}" '
                    f'fill="{colour}" fill-opacity="0.18" stroke="none"/>'
                )
            points = " ".join(
                f"{_f(px(x))},{_f(py(y))}"
                for x, y in zip(line.x[finite], line.y[finite], strict=True)
            )
            out.append(
                f'<polyline points="{points}" fill="none" stroke="{colour}" '
                f'stroke-width="2" stroke-linejoin="round"{dash_attr}>'
                f"<title>{escape(line.label)}</title></polyline>"
            )
            if int(finite.sum()) == 1:  # a lone point draws no line
                x0, y0 = float(line.x[finite][0]), float(line.y[finite][0])
                out.append(f'<circle cx="{_f(px(x0))}" cy="{_f(py(y0))}" r="3" fill="{colour}"/>')
            out.append("</g>")
        row_y = bottom + _AXIS_SPACE + _LEGEND_ROW * index + 6
        out.append(
            f'<line x1="{_f(left)}" y1="{_f(row_y - 4)}" x2="{_f(left + 24)}" '
            f'y2="{_f(row_y - 4)}" stroke="{colour}" stroke-width="2"{dash_attr}/>'
        )
        suffix = "" if finite.any() else " (no data yet)"
        out.append(
            f'<text x="{_f(left + 32)}" y="{_f(row_y)}">{escape(line.label + suffix)}</text>'
        )
    out.append("</svg>")
    return "\n".join(out) + "\n"
