"""The fitted Gaussian process's posterior: mean, standard deviation and their exact
gradients, vectorised over many points, and the best upper confidence bound of a batch
found with the exact value computed only where a bound can still win."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.linalg.blas import dtrsv
from scipy.spatial.distance import cdist

from robofarm.worker.kernels import (
    BLOCK_ENTRIES,
    CHUNK,
    KERNEL_ERROR,
    SUM_ERROR,
    TINY,
    matern,
    matern_and_slope,
    single_kernels,
    single_operands,
)

FloatArray = NDArray[np.float64]
FIRST_EXACT = 64
"""Points of a random batch whose exact acquisition is computed first (``best_ucb``)."""


@dataclass(frozen=True)
class Posterior:
    """The GP's predictions in the fitness unit, vectorised, with an exact gradient.

    ``train``, ``weights`` (K^-1 y in standardised units) and the lower Cholesky factor
    ``chol`` of K are the fitted regressor's ``X_train_``, ``alpha_`` and ``L_``;
    ``y_mean``/``y_std`` undo the standardisation as ``normalize_y=True`` does.
    """

    train: FloatArray
    weights: FloatArray
    chol: FloatArray
    length_scale: float
    nu: float
    y_mean: float
    y_std: float

    def mean_std(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and standard deviation at each row of ``points``."""
        cross = self._cross(points)
        return self.y_mean + self.y_std * (cross @ self.weights), self._std(cross)

    def _cross(self, points: FloatArray) -> FloatArray:
        scale = self.length_scale
        return matern(cdist(points / scale, self.train / scale), self.nu)

    def _std(self, cross: FloatArray) -> FloatArray:
        solved = solve_triangular(self.chol, cross.T, lower=True, check_finite=False)
        variance = np.maximum(1.0 - np.einsum("ij,ij->j", solved, solved), 0.0)
        std: FloatArray = self.y_std * np.sqrt(variance)
        return std

    @cached_property
    def _diagonal(self) -> FloatArray:
        """The kernel matrix's diagonal (1 plus the fit's jitter), from its factor."""
        diagonal: FloatArray = np.einsum("ij,ij->i", self.chol, self.chol)
        return diagonal

    @cached_property
    def _largest_eigenvalue_bound(self) -> float:
        """Gershgorin's bound on the kernel matrix's largest eigenvalue: its largest row
        sum (every entry is positive), ``L (L^T 1)`` from the factor."""
        row_sums = self.chol @ (self.chol.T @ np.ones(self.chol.shape[0]))
        return float(np.max(row_sums))

    def best_ucb(self, points: FloatArray, kappa: float) -> tuple[int, float]:
        """Where among ``points`` mean + kappa std is highest (the first of equal ones), and
        that value: what ``argmax`` of ``mean_std``'s values gives, at a fraction of its
        cost.

        Every point gets a cheap upper bound of its value (``_screening_bounds``: single
        precision with a proven margin; ``_double_bounds`` where single precision cannot
        hold the distances).  The exact value (``mean_std``'s arithmetic on those points'
        own kernel rows) is computed for the points of highest bound until no point left
        has a bound within ``slack`` of the best exact value; the points skipped cannot be
        the maximum.  At 500 samples the best point of either batch lies some 1e-3 standard
        deviations above every other (measured on the recorded 500-sample run), far beyond
        the margins, so a few dozen points get exact values.
        """
        upper = self._screening_bounds(points, kappa)
        if upper is None:
            upper = self._double_bounds(points, kappa)
        # rounding of the exact path is far below this; a larger slack only costs time
        slack = 1e-9 * self.y_std * (1.0 + kappa)
        order = np.argsort(-upper, kind="stable")
        done = np.zeros(len(points), dtype=bool)
        values = np.full(len(points), -np.inf)
        chunk = order[:FIRST_EXACT]
        while chunk.size:
            cross = self._cross(points[chunk])
            mean = self.y_mean + self.y_std * (cross @ self.weights)
            values[chunk] = mean + kappa * self._std(cross)
            done[chunk] = True
            best_value = float(np.max(values))
            chunk = np.flatnonzero(~done & (upper >= best_value - slack))
        best_index = int(np.argmax(values))
        return best_index, float(values[best_index])

    def _double_bounds(self, points: FloatArray, kappa: float) -> FloatArray:
        """Upper bounds of mean + kappa std from the exact kernel values.

        Conditioning on fewer samples can only leave more variance, so the variance given
        only the nearest sample, 1 - k_j^2 / K_jj, is an upper bound, and so is
        1 - |k|^2 / lambda_max(K), since k^T K^-1 k >= |k|^2 / lambda_max.
        """
        cross = self._cross(points)
        mean = self.y_mean + self.y_std * (cross @ self.weights)
        nearest = np.max(cross * cross / self._diagonal, axis=1)
        spread = np.einsum("ij,ij->i", cross, cross) / self._largest_eigenvalue_bound
        variance_bound = np.clip(1.0 - np.maximum(nearest, spread), 0.0, 1.0)
        upper: FloatArray = mean + kappa * (self.y_std * np.sqrt(variance_bound))
        return upper

    @cached_property
    def _chunked_weights(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The weights' positive parts and the negatives' magnitudes in float32, sample j
        in column j // ``CHUNK``: a product with them sums each chunk of samples."""
        count = len(self.weights)
        columns = np.arange(count) // CHUNK
        positive = np.zeros((count, int(columns[-1]) + 1), dtype=np.float32)
        negative = np.zeros_like(positive)
        positive[np.arange(count), columns] = np.maximum(self.weights, 0.0)
        negative[np.arange(count), columns] = np.maximum(-self.weights, 0.0)
        return positive, negative

    def _screening_bounds(self, points: FloatArray, kappa: float) -> FloatArray | None:
        """Upper bounds of mean + kappa std for every point, from single-precision kernels.

        The exact path spends its time on the distances and exponentials of all
        points x samples; here both are single precision (``single_kernels``: a lower
        and an upper bound of every kernel value, proven), so a batch costs a third of
        the exact values.  The mean is bounded by pairing each weight's sign with the
        kernel bound that maximises its term, the standard deviation by the nearest
        sample's variance, 1 - k_j^2 / K_jj, from the kernel's lower bound.  None when
        single precision cannot hold the scaled distances (an extreme length scale) or the
        weights (beyond 1e30: a nearly singular kernel matrix); the caller then uses
        ``_double_bounds``.  Terms that fall below float32's normal range err by less than
        1e-44 each, far below the screening's slack.
        """
        if not float(np.max(np.abs(self.weights))) <= 1e30:
            return None
        operands = single_operands(points, self.train, self.length_scale, self.nu)
        if operands is None:
            return None
        positive, negative = self._chunked_weights
        upper_sum = np.empty(len(points))
        lower_sum = np.empty(len(points))
        lower_max = np.empty(len(points))
        block = max(1, BLOCK_ENTRIES // len(self.weights))
        for start in range(0, len(points), block):
            rows = slice(start, start + block)
            upper, lower = single_kernels(operands, rows, self.nu)
            upper_sum[rows] = np.sum(upper @ positive, axis=1, dtype=np.float64)
            lower_sum[rows] = np.sum(lower @ negative, axis=1, dtype=np.float64)
            lower_max[rows] = np.max(lower, axis=1)
        # each true term within KERNEL_ERROR (relative) and TINY of its bound, and
        # each sum within SUM_ERROR of the exact sum of the computed terms
        grow = (1.0 + KERNEL_ERROR) * (1.0 + SUM_ERROR)
        shrink = (1.0 - KERNEL_ERROR) * (1.0 - SUM_ERROR)
        tiny_positive = TINY * float(np.sum(np.maximum(self.weights, 0.0)))
        tiny_negative = TINY * float(np.sum(np.maximum(-self.weights, 0.0)))
        mean = (
            grow * upper_sum + tiny_positive - np.maximum(shrink * lower_sum - tiny_negative, 0.0)
        )
        nearest = np.maximum((1.0 - KERNEL_ERROR) * lower_max - TINY, 0.0)
        explained = nearest * nearest / (float(np.max(self._diagonal)) * (1.0 + 1e-12))
        variance_bound = np.clip(1.0 - explained, 0.0, 1.0)
        upper_value: FloatArray = self.y_mean + self.y_std * (
            mean + kappa * np.sqrt(variance_bound)
        )
        return upper_value

    def mean_std_gradients(self, point: FloatArray) -> tuple[float, float, FloatArray, FloatArray]:
        """Mean, standard deviation and their gradients at one point.

        Called some 30 times per L-BFGS-B run, so it avoids scipy's checking wrappers:
        BLAS ``dtrsv`` on the Fortran-ordered factor costs 1 us against 11 us for
        ``solve_triangular`` (the whole call is about 20 us for 30 samples).
        """
        inverse_scale = 1.0 / self.length_scale
        offset = (point[None, :] - self.train) * inverse_scale
        r = np.sqrt(np.einsum("ij,ij->i", offset, offset))
        cross, slope = matern_and_slope(r, self.nu)
        jacobian = (slope * inverse_scale)[:, None] * offset
        solved = np.asarray(dtrsv(self.chol, cross, lower=1), dtype=np.float64)
        k_inv_cross = np.asarray(dtrsv(self.chol, solved, lower=1, trans=1), dtype=np.float64)
        variance = 1.0 - float(solved @ solved)
        mean = self.y_mean + self.y_std * float(cross @ self.weights)
        mean_grad = self.y_std * (self.weights @ jacobian)
        if variance > 0.0:
            std = math.sqrt(variance)
            std_grad = (-self.y_std / std) * (k_inv_cross @ jacobian)
        else:
            std = 0.0
            std_grad = np.zeros_like(point)
        return mean, self.y_std * std, mean_grad, std_grad
