"""The Matérn kernels of the learner's Gaussian process: scikit-learn's closed forms in
double precision, and single-precision bounds of them with a proven margin, which let a
10,000-point batch be screened cheaply before its few candidates are computed exactly
(``worker.posterior``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
SUPPORTED_NU = (0.5, 1.5, 2.5, math.inf)
"""Matérn smoothness values with a closed form (scikit-learn's special cases)."""


def matern(r: FloatArray, nu: float) -> FloatArray:
    """Matérn correlation at scaled distance ``r`` (scikit-learn's closed forms)."""
    if nu == 0.5:
        return np.exp(-r)
    if nu == 1.5:
        s = math.sqrt(3.0) * r
        return (1.0 + s) * np.exp(-s)
    if nu == 2.5:
        # (1 + s + s * s / 3) * exp(-s), evaluated in that order, with two temporaries
        # instead of six: for 10,000 x 500 distances the allocations cost more than the
        # arithmetic.
        s = math.sqrt(5.0) * r
        value = 1.0 + s
        square = np.multiply(s, s)
        square /= 3.0
        value += square
        np.negative(s, out=s)
        np.exp(s, out=s)
        value *= s
        return value
    return np.exp(-0.5 * r * r)


def matern_and_slope(r: FloatArray, nu: float) -> tuple[FloatArray, FloatArray]:
    """``matern`` and the slope ``(dk/dr) / r``, sharing their one exponential.

    The slope times ``(x - x_i) / l**2`` is the kernel's gradient in ``x``; it is finite
    at ``r = 0`` for nu >= 3/2, and for nu = 1/2 (no gradient there) 0 is returned.  The
    L-BFGS-B runs on the acquisition call this some 800 times per suggestion at 500
    samples, hence one exponential instead of two.
    """
    if nu == 0.5:
        e = np.exp(-r)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(r > 0.0, -e / r, 0.0)
        return e, np.asarray(slope, dtype=np.float64)
    if nu == 1.5:
        s = math.sqrt(3.0) * r
        e = np.exp(-s)
        return (1.0 + s) * e, -3.0 * e
    if nu == 2.5:
        s = math.sqrt(5.0) * r
        e = np.exp(-s)
        linear = 1.0 + s
        return (linear + s * s / 3.0) * e, -(5.0 / 3.0) * linear * e
    e = np.exp(-0.5 * r * r)
    return e, -e


# --- single-precision bounds of kernel values (``Posterior._screening_bounds``) ----------

_UNIT = 2.0**-24
"""float32's unit roundoff."""
KERNEL_ERROR = 32 * _UNIT
"""Relative error of a single-precision Matérn value from its bounded argument: numpy's
float32 ``exp`` is within 2.5 ulp (3.5 units of roundoff, measured over [-87.3, 0]), the
polynomial and the square root's rounding within 9 more."""
TINY = 1e-30
"""Above every Matérn value where float32's ``exp`` underflows (argument beyond 87:
(1 + 87 + 87**2 / 3) e^-87 = 4e-35), where the relative error no longer holds."""
CHUNK = 64
"""Samples per single-precision partial sum of weighted kernel values."""
SUM_ERROR = (CHUNK + 8) * _UNIT
"""Relative error of those sums: non-negative terms, at most 63 roundings each in any
order (exact zeros, the other chunks' columns, add none), weights rounded to float32,
and the partial sums added in double precision."""
BLOCK_ENTRIES = 1 << 18
"""Points x samples per single-precision block (1 MB of float32: it stays in the cache)."""
_SMOOTHNESS_SCALE = {0.5: 1.0, 1.5: math.sqrt(3.0), 2.5: math.sqrt(5.0), math.inf: 1.0}
"""s = scale * r, the variable of each closed form (r itself for the squared exponential,
whose form takes s^2)."""


def _single_matern(square: NDArray[np.float32], nu: float) -> NDArray[np.float32]:
    """Matérn correlation of ``square`` = s^2 (``_SMOOTHNESS_SCALE``), in single precision,
    overwriting ``square``; negative squares (rounding) count as 0."""
    np.maximum(square, 0.0, out=square)
    if nu == math.inf:
        square *= np.float32(-0.5)
        return np.exp(square, out=square)
    s = np.sqrt(square)
    if nu == 0.5:
        np.negative(s, out=s)
        return np.exp(s, out=s)
    if nu == 1.5:
        value = s + np.float32(1.0)
    else:
        value = square
        value *= np.float32(1.0 / 3.0)
        value += s
        value += np.float32(1.0)
    np.negative(s, out=s)
    np.exp(s, out=s)
    value *= s
    return value


@dataclass(frozen=True)
class SingleOperands:
    """Augmented float32 rows whose products bound squared scaled distances
    (``single_operands``): ``below @ other <= s^2 <= above @ other``, entry by entry."""

    below: NDArray[np.float32]
    above: NDArray[np.float32]
    other: NDArray[np.float32]


def single_operands(
    points: FloatArray, train: FloatArray, length_scale: float, nu: float
) -> SingleOperands | None:
    """The operands of ``single_kernels``; None when float32 cannot hold the distances.

    Why the products bound s^2: both sets are shifted to the batch's mean and scaled (a,
    b), rounded to float32 (relative error u per coordinate, so |s - s'| <= 1.01 u
    (|a| + |b|) for the distance s' of the rounded points), and s'^2 = |a|^2 + |b|^2 -
    2 a.b is one float32 product of augmented vectors of K = d + 5 terms, whose rounding
    is at most gamma_K (|a| + |b|)^2 in any summation order.  The product adds (or
    subtracts) m (|a| + |b|)^2 with m = (K + 16) u, more than that rounding, the
    coordinates' and the square root's together: a margin of every entry's own (near
    pairs, whose s^2 is small, get a small one).
    """
    origin = points.mean(axis=0)
    scale = _SMOOTHNESS_SCALE[nu] / length_scale
    left = ((points - origin) * scale).astype(np.float32)
    right = ((train - origin) * scale).astype(np.float32)
    left_square = np.einsum("ij,ij->i", left.astype(np.float64), left.astype(np.float64))
    right_square = np.einsum("ij,ij->i", right.astype(np.float64), right.astype(np.float64))
    left_norm = np.sqrt(left_square) * (1.0 + 1e-12)
    right_norm = np.sqrt(right_square) * (1.0 + 1e-12)
    reach = (float(np.max(left_norm)) + float(np.max(right_norm))) ** 2
    if not math.isfinite(reach) or reach > 1e30:
        return None
    dims = points.shape[1]
    margin = (dims + 5 + 16) * _UNIT
    augmented = np.empty((len(right), dims + 5), dtype=np.float32)
    augmented[:, :dims] = -2.0 * right
    augmented[:, dims] = 1.0
    augmented[:, dims + 1] = right_square
    augmented[:, dims + 2] = 1.0
    augmented[:, dims + 3] = right_norm
    augmented[:, dims + 4] = right_norm * right_norm
    below = np.empty((len(points), dims + 5), dtype=np.float32)
    below[:, :dims] = left
    below[:, dims] = left_square
    below[:, dims + 1] = 1.0
    below[:, dims + 2] = -margin * left_norm * left_norm
    below[:, dims + 3] = -2.0 * margin * left_norm
    below[:, dims + 4] = -margin
    above = below.copy()
    above[:, dims + 2 :] *= -1.0
    return SingleOperands(below=below, above=above, other=augmented.T.copy())


def single_kernels(
    operands: SingleOperands, rows: slice, nu: float
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Single-precision Matérn values of ``rows`` x samples, an upper and a lower one.

    Every true kernel value k satisfies ``lower (1 - e) - t <= k <= upper (1 + e) + t``
    with e = ``KERNEL_ERROR`` and t = ``TINY``: every closed form decreases in s, so
    the kernel of the lower bound of s^2 bounds k from above, that of the upper bound
    from below, up to its own rounding.
    """
    upper = _single_matern(operands.below[rows] @ operands.other, nu)
    lower = _single_matern(operands.above[rows] @ operands.other, nu)
    return upper, lower
