"""Per-robot Bayesian optimisation of controller parameters, configured as the paper's.

Every newborn robot tunes its (amplitude, phase) pairs, all in [0, 1], with a small
budget of objective evaluations (30 in de Bruin et al.); its fitness is the best sample.
The first sample is the robot's own (inherited) parameters, every later one a suggestion.
The paper drives bayes_opt 1.4.3 (``evolve_and_learn/main.py:196-245``, ``config.py``);
each suggestion here does what that code does, in this order:

1. Fit a Gaussian process to every sample so far: scikit-learn's regressor with a Matérn
   nu = 5/2 kernel whose single (isotropic) length scale starts at 0.2 and is fitted by
   marginal likelihood within [0.19, 0.21] (L-BFGS-B from 0.2 and from 5 random
   log-uniform restarts), ``alpha = 1e-100`` on the diagonal and ``normalize_y=True``
   (targets standardised; a zero spread counts as 1, so motionless robots are safe).
2. Maximise UCB = mean + 3 std as bayes_opt's ``acq_max``: the best of 10,000 uniform
   random points, then L-BFGS-B within the bounds from 10 further uniform random starts;
   a start's optimum replaces the best when the run succeeded and its value is at least
   as high; the winner is clipped into the bounds.
3. Try 10,000 Gaussian steps (sigma 0.001) around the best sample so far (the latest of
   equal fitnesses, as the paper's ``>=`` keeps it) and take the step with the highest
   UCB if it beats the suggestion's.

Why not skopt's ``Optimizer``
-----------------------------
scikit-optimize is the project's BO library, and what this module takes from it is its
Gaussian process: skopt's ``Matern`` in the scikit-learn regressor that
``skopt.learning.GaussianProcessRegressor`` extends, whose ``fit`` is the
marginal-likelihood fit bayes_opt runs.  skopt's subclass adds only the inverse of the
kernel matrix for its own ``predict`` (two n x n x n products per fit, 20 ms at 500
samples), which nothing here reads, so the fit is scikit-learn's regressor's, step by
step and expression for expression (``fit_posterior``), with skopt's kernel computing
its matrix and gradient once per pair (``_FitMatern``): the same numbers, bit for bit.
skopt's ``Optimizer`` itself cannot be configured as the paper: its ``"lbfgs"``
acquisition optimiser starts L-BFGS from the best sampled points (not from 10 random
ones), works in its own transformed space, and has no place for step 3; it also draws
its candidates in pure Python (``Space.rvs``/``transform``: 42 ms per sample for 10,000
points in 20 dimensions, measured), a quarter of the whole 5 % budget below.  So the
acquisition is maximised here with scipy's L-BFGS-B on a vectorised posterior.

Why an analytic gradient and a vectorised posterior
---------------------------------------------------
bayes_opt evaluates the acquisition through ``gp.predict`` and lets L-BFGS-B take
finite differences, i.e. d + 1 predictions per gradient, each with scikit-learn's input
checking: 0.07-0.5 s per suggestion in 20 dimensions (measured in the reference venv),
and the paper's 10,000 steps of 3. add one ``predict`` call each.  Here the posterior
is computed from the fitted regressor's Cholesky factor ``L_`` and weights ``alpha_``:
one matrix product and one triangular solve for all 10,000 candidates at once, and for
L-BFGS-B the exact gradient of UCB (Matérn 5/2 is twice differentiable, so the gradient
exists everywhere; ``std``'s gradient is taken as 0 where the variance vanishes, at the
samples themselves), so each L-BFGS-B step costs one evaluation instead of d + 1.
``tests/worker/test_learning.py`` checks the posterior against ``predict`` and the
gradient against finite differences.

What grows with the samples, and what is done about it
------------------------------------------------------
At 500 samples (the post-hoc phase, the budget study) each likelihood evaluation of the
fit factors and inverts a 500 x 500 matrix, and each 10,000-point batch needs the
kernel values of every point against every sample (5 million distances and
exponentials) and a triangular solve against the factor (10,000 x 500 x 500 / 2
products).  Every suggestion must stay what it was to the last bit in practice, not
only to 1e-9: L-BFGS-B amplifies rounding (a different float64 ``exp``, numpy's AVX-512
one instead of libm's, moves the 6th suggestion of a 20-parameter run by 8e-6 and every
later one by up to 1, which is why ``worker.numerics`` keeps numpy off it), so the
posterior, its gradient and the fit's likelihood values are computed with
scikit-learn's arithmetic, and only work whose result is thrown away or only compared
is cut:

* the fit's L-BFGS-B runs share their likelihood values (``_Likelihood``: most runs
  end on the same bound of the length scale), the chosen length scale's factor is the
  fitted one (scikit-learn factors it again), and the kernel matrix and gradient are
  computed once per pair (``_FitMatern``, bit for bit skopt's);
* a batch's best point (``Posterior.best_ucb``) gets exact values only where an upper
  bound can still beat the best exact value: the bounds come from single-precision
  distances and exponentials with a proven margin (``_single_kernels``; a third of the
  exact kernel's cost), and the exact values, from the points' own kernel rows, are
  computed for a few dozen points at 500 samples.

``tests/worker/test_learning_reference.py`` compares whole runs with ones recorded before
these shortcuts, to 1e-9; ``tests/worker/test_learning.py`` the fit's kernel and the fit
with skopt's and scikit-learn's, bit for bit.  What still grows is the fit: seven
likelihood evaluations of a factor and an n x n inverse each (scikit-learn's
``cho_solve`` of the identity, whose rounding a cheaper inverse would change), about
two thirds of a suggestion at 500 samples; then the batches' single-precision passes
(a quarter) and the L-BFGS-B runs on the acquisition.

Where this differs from the paper's code, deliberately
------------------------------------------------------
* The steps of 3. are clipped into [0, 1]; the paper's are not, so its robots can be
  given amplitudes or phases up to a few thousandths outside the bounds.  Here the
  learned parameters are written back into genomes, which must stay within [0, 1].
* The paper draws those steps from numpy's unseeded global generator; here every random
  choice (restarts of the fit, candidates, starts, steps) comes from generators derived
  from ``seed`` through ``numpy.random.SeedSequence``, so the same seed gives the same
  samples bit for bit, and the global generator is never touched.
* With ``alpha = 1e-100`` a repeated or nearly repeated sample makes the kernel matrix
  singular; scikit-learn then raises and the paper's run would stop.  Here the fit is
  retried with a larger diagonal (1e-10, then 100x more each time) instead.
* The reported best is the *earliest* sample of the highest fitness (step 3. follows
  the paper and centres on the latest of equal ones).

Cost (``python -m robofarm.bench.learn``: optimizer milliseconds per sample over 30 samples,
best of 3 runs, synthetic objective, wall clock of one process on the shared 2-core
machine, an AMD EPYC with AVX-512, at a load average of 1-2; before the single-precision
screening and the fit's shortcuts in brackets, measured beside it)::

    ==========  ===========
    parameters  ms/sample
    ==========  ===========
    2           11.0 (12.5)
    6           12.2 (14.6)
    12          13.1 (14.7)
    20          13.1 (14.4)
    ==========  ===========

The cost hardly depends on the dimension: at 30 samples a suggestion is mostly the two
10,000-point batches and the ten L-BFGS-B runs on the acquisition (in 20 dimensions most
random starts lie where the acquisition is flat and stop at once), the fit a tenth.
With the samples it grows (CPU seconds of one ``suggest`` after the first N samples of
``tests/worker/learning_reference_500.json``, search seed 7, best of 5, the same
session): 0.019 s at 30 (0.024 before), 0.027 at 100 (0.039), 0.044 at 250 (0.077),
0.105 at 499 (0.180), 0.051 s on average over a 500-sample run (0.084); at 500 samples
the fit is two thirds of it.  A 30-s trial of the bench robot under the ``paper`` preset
costs 2.1 CPU seconds on this machine (3.7 on the previous one, under load), so the 5 %
goal allows 105 ms per sample; ``robofarm bench learn`` measures the ratio on a real
robot under ``paper``, at 30 and at 500 samples.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache, cached_property
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.linalg.blas import dtrsv
from scipy.optimize import minimize
from scipy.spatial.distance import cdist, pdist, squareform
from skopt.learning.gaussian_process.kernels import Matern
from threadpoolctl import ThreadpoolController

from robofarm.worker import numerics

__all__ = [
    "Acquisition",
    "LearningResult",
    "LearningSettings",
    "Posterior",
    "Sample",
    "UpperConfidenceBound",
    "fit_posterior",
    "learn",
    "maximise_acquisition",
    "refine_around",
    "suggest",
]

FloatArray = NDArray[np.float64]
Objective = Callable[[np.ndarray], float]

# Matérn smoothness values with a closed form (scikit-learn's special cases).
SUPPORTED_NU = (0.5, 1.5, 2.5, math.inf)
# Diagonal jitters tried in turn when the kernel matrix is not positive definite.
JITTER_LADDER = (1e-10, 1e-8, 1e-6, 1e-4)
# Points of a random batch whose exact acquisition is computed first (``best_ucb``).
_FIRST_EXACT = 64


def _require_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def _require_positive_float(name: str, value: object, *, allow_inf: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    number = float(value)
    if math.isnan(number) or number <= 0.0 or (math.isinf(number) and not allow_inf):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


@dataclass(frozen=True, kw_only=True)
class LearningSettings:
    """Knobs of one robot's learning run; the defaults are the paper's.

    Numbers are stored as plain ``int``/``float`` (numpy scalars are converted) so that
    settings compare, hash and serialise identically whatever the caller passed in.
    """

    budget: int = 30
    """Objective evaluations including x0; 1 means no learning at all."""
    kappa: float = 3.0
    """UCB exploration weight (paper: 3)."""
    length_scale: float = 0.2
    """Initial Matérn length scale in the unit-cube parameter space (paper: 0.2)."""
    length_scale_bounds: tuple[float, float] = (0.19, 0.21)
    """Range the marginal likelihood may move the length scale in (paper: 0.2 +- 0.01);
    equal bounds fix it."""
    nu: float = 2.5
    """Matérn smoothness (paper: 5/2): 0.5, 1.5, 2.5 or ``inf`` (squared exponential)."""
    alpha: float = 1e-100
    """Added to the kernel's diagonal (paper: 1e-100; the simulation is deterministic)."""
    n_restarts: int = 5
    """Random restarts of the length-scale fit (bayes_opt's ``n_restarts_optimizer``)."""
    n_warmup: int = 10_000
    """Uniform random points the acquisition is evaluated on (``acq_max``'s ``n_warmup``)."""
    n_starts: int = 10
    """Random starts of L-BFGS-B on the acquisition (``acq_max``'s ``n_iter``)."""
    n_steps: int = 10_000
    """Gaussian steps tried around the best sample (paper's main.py; 0 skips them)."""
    step_sigma: float = 0.001
    """Standard deviation of those steps (paper's ``NEIGHBOUR_SCALE``)."""
    patience: int | None = None
    """Stop early once this many consecutive samples have not improved on the best (the
    budget study's "until no further improvement"); ``budget`` stays the most samples.
    None (every run and post-hoc job) always spends the whole budget."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "budget", _require_int("budget", self.budget, 1))
        set_(self, "kappa", _require_positive_float("kappa", self.kappa))
        set_(self, "length_scale", _require_positive_float("length_scale", self.length_scale))
        set_(self, "length_scale_bounds", self._checked_bounds())
        nu = _require_positive_float("nu", self.nu, allow_inf=True)
        if nu not in SUPPORTED_NU:
            raise ValueError(f"nu must be one of 0.5, 1.5, 2.5, inf, got {self.nu!r}")
        set_(self, "nu", nu)
        set_(self, "alpha", _require_positive_float("alpha", self.alpha))
        set_(self, "n_restarts", _require_int("n_restarts", self.n_restarts, 0))
        set_(self, "n_warmup", _require_int("n_warmup", self.n_warmup, 1))
        set_(self, "n_starts", _require_int("n_starts", self.n_starts, 0))
        set_(self, "n_steps", _require_int("n_steps", self.n_steps, 0))
        set_(self, "step_sigma", _require_positive_float("step_sigma", self.step_sigma))
        if self.patience is not None:
            set_(self, "patience", _require_int("patience", self.patience, 1))

    def _checked_bounds(self) -> tuple[float, float]:
        bounds = self.length_scale_bounds
        if not isinstance(bounds, tuple) or len(bounds) != 2:
            raise ValueError(f"length_scale_bounds must be a (low, high) tuple, got {bounds!r}")
        low = _require_positive_float("length_scale_bounds", bounds[0])
        high = _require_positive_float("length_scale_bounds", bounds[1])
        if not low <= self.length_scale <= high:
            raise ValueError(
                f"length_scale_bounds must contain length_scale {self.length_scale}, got {bounds!r}"
            )
        return (low, high)


@dataclass(frozen=True)
class Sample:
    """One evaluated parameter vector, kept so results can be stored and replayed."""

    params: tuple[float, ...]
    fitness: float


@dataclass(frozen=True)
class LearningResult:
    """Outcome of one learning run.

    The two timings are separate so the lead can check that the optimiser stays a small
    fraction of the simulation cost.
    """

    best_fitness: float
    best_params: tuple[float, ...]
    samples: tuple[Sample, ...]
    simulation_seconds: float
    optimizer_seconds: float


# --- the Gaussian process ----------------------------------------------------------------


def _matern(r: FloatArray, nu: float) -> FloatArray:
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


def _matern_and_slope(r: FloatArray, nu: float) -> tuple[FloatArray, FloatArray]:
    """``_matern`` and the slope ``(dk/dr) / r``, sharing their one exponential.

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
_KERNEL_ERROR = 32 * _UNIT
"""Relative error of a single-precision Matérn value from its bounded argument: numpy's
float32 ``exp`` is within 2.5 ulp (3.5 units of roundoff, measured over [-87.3, 0]), the
polynomial and the square root's rounding within 9 more."""
_TINY = 1e-30
"""Above every Matérn value where float32's ``exp`` underflows (argument beyond 87:
(1 + 87 + 87**2 / 3) e^-87 = 4e-35), where the relative error no longer holds."""
_CHUNK = 64
"""Samples per single-precision partial sum of weighted kernel values."""
_SUM_ERROR = (_CHUNK + 8) * _UNIT
"""Relative error of those sums: non-negative terms, at most 63 roundings each in any
order (exact zeros, the other chunks' columns, add none), weights rounded to float32,
and the partial sums added in double precision."""
_BLOCK_ENTRIES = 1 << 18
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
class _SingleOperands:
    """Augmented float32 rows whose products bound squared scaled distances
    (``_single_operands``): ``below @ other <= s^2 <= above @ other``, entry by entry."""

    below: NDArray[np.float32]
    above: NDArray[np.float32]
    other: NDArray[np.float32]


def _single_operands(
    points: FloatArray, train: FloatArray, length_scale: float, nu: float
) -> _SingleOperands | None:
    """The operands of ``_single_kernels``; None when float32 cannot hold the distances.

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
    return _SingleOperands(below=below, above=above, other=augmented.T.copy())


def _single_kernels(
    operands: _SingleOperands, rows: slice, nu: float
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Single-precision Matérn values of ``rows`` x samples, an upper and a lower one.

    Every true kernel value k satisfies ``lower (1 - e) - t <= k <= upper (1 + e) + t``
    with e = ``_KERNEL_ERROR`` and t = ``_TINY``: every closed form decreases in s, so
    the kernel of the lower bound of s^2 bounds k from above, that of the upper bound
    from below, up to its own rounding.
    """
    upper = _single_matern(operands.below[rows] @ operands.other, nu)
    lower = _single_matern(operands.above[rows] @ operands.other, nu)
    return upper, lower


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
        return _matern(cdist(points / scale, self.train / scale), self.nu)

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
        chunk = order[:_FIRST_EXACT]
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
        in column j // ``_CHUNK``: a product with them sums each chunk of samples."""
        count = len(self.weights)
        columns = np.arange(count) // _CHUNK
        positive = np.zeros((count, int(columns[-1]) + 1), dtype=np.float32)
        negative = np.zeros_like(positive)
        positive[np.arange(count), columns] = np.maximum(self.weights, 0.0)
        negative[np.arange(count), columns] = np.maximum(-self.weights, 0.0)
        return positive, negative

    def _screening_bounds(self, points: FloatArray, kappa: float) -> FloatArray | None:
        """Upper bounds of mean + kappa std for every point, from single-precision kernels.

        The exact path spends its time on the distances and exponentials of all
        points x samples; here both are single precision (``_single_kernels``: a lower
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
        operands = _single_operands(points, self.train, self.length_scale, self.nu)
        if operands is None:
            return None
        positive, negative = self._chunked_weights
        upper_sum = np.empty(len(points))
        lower_sum = np.empty(len(points))
        lower_max = np.empty(len(points))
        block = max(1, _BLOCK_ENTRIES // len(self.weights))
        for start in range(0, len(points), block):
            rows = slice(start, start + block)
            upper, lower = _single_kernels(operands, rows, self.nu)
            upper_sum[rows] = np.sum(upper @ positive, axis=1, dtype=np.float64)
            lower_sum[rows] = np.sum(lower @ negative, axis=1, dtype=np.float64)
            lower_max[rows] = np.max(lower, axis=1)
        # each true term within _KERNEL_ERROR (relative) and _TINY of its bound, and
        # each sum within _SUM_ERROR of the exact sum of the computed terms
        grow = (1.0 + _KERNEL_ERROR) * (1.0 + _SUM_ERROR)
        shrink = (1.0 - _KERNEL_ERROR) * (1.0 - _SUM_ERROR)
        tiny_positive = _TINY * float(np.sum(np.maximum(self.weights, 0.0)))
        tiny_negative = _TINY * float(np.sum(np.maximum(-self.weights, 0.0)))
        mean = (
            grow * upper_sum + tiny_positive - np.maximum(shrink * lower_sum - tiny_negative, 0.0)
        )
        nearest = np.maximum((1.0 - _KERNEL_ERROR) * lower_max - _TINY, 0.0)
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
        cross, slope = _matern_and_slope(r, self.nu)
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


def _condensed_gradient(squares: FloatArray, values: FloatArray, nu: float) -> FloatArray:
    """scikit-learn's Matérn gradient in log length scale, on the condensed distances.

    ``squares`` are the squared scaled distances (``pdist(X / l) ** 2``), ``values`` the
    kernel's; every expression is scikit-learn's own, in its order, so each entry is the
    same number, computed once per pair instead of twice.
    """
    if nu == 0.5:
        denominator = np.sqrt(squares)
        divided = np.zeros_like(squares)
        np.divide(squares, denominator, out=divided, where=denominator != 0)
        gradient: FloatArray = values * divided
    elif nu == 1.5:
        gradient = 3 * squares * np.exp(-np.sqrt(3 * squares))
    elif nu == 2.5:
        root = np.sqrt(5 * squares)
        gradient = 5.0 / 3.0 * squares * (root + 1) * np.exp(-root)
    else:
        gradient = squares * values
    return gradient


class _FitMatern(Matern):  # type: ignore[misc]  # skopt is untyped
    """skopt's Matérn whose kernel matrix with gradient, the fit's, costs half as much.

    scikit-learn computes the gradient on the square matrix (every pair twice, and a
    second ``pdist`` of nothing but its squares); this computes each entry once, on the
    condensed distances, with scikit-learn's expressions, and spreads it with
    ``squareform``: the matrix and the gradient are the same numbers, bit for bit
    (``tests/worker/test_learning.py``), so the fit takes exactly its steps.  Anything
    else (fixed or anisotropic length scales, other nu, ``Y``) is skopt's own code.
    """

    def __call__(
        self, X: FloatArray, Y: FloatArray | None = None, eval_gradient: bool = False
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        nu = float(self.nu)
        if (
            Y is not None
            or not eval_gradient
            or self.anisotropic
            or self.hyperparameter_length_scale.fixed
            or nu not in SUPPORTED_NU
        ):
            result: FloatArray | tuple[FloatArray, FloatArray] = super().__call__(
                X, Y, eval_gradient
            )
            return result
        X = np.atleast_2d(X)
        dists = pdist(X / np.squeeze(self.length_scale).astype(float), metric="euclidean")
        if nu == 0.5:
            values = np.exp(-dists)
        elif nu == 1.5:
            scaled = dists * math.sqrt(3)
            values = (1.0 + scaled) * np.exp(-scaled)
        elif nu == 2.5:
            scaled = dists * math.sqrt(5)
            values = (1.0 + scaled + scaled**2 / 3.0) * np.exp(-scaled)
        else:
            values = np.exp(-(dists**2) / 2.0)
        kernel = squareform(values)
        np.fill_diagonal(kernel, 1)
        gradient = squareform(_condensed_gradient(dists**2, values, nu))[:, :, np.newaxis]
        return kernel, gradient

    def matrix(self, X: FloatArray) -> FloatArray:
        """The kernel matrix alone: skopt's."""
        return np.asarray(super().__call__(X), dtype=np.float64)


def _standardisation(targets: FloatArray) -> tuple[float, float]:
    """Mean and spread as scikit-learn's ``normalize_y`` computes them (tiny spread -> 1)."""
    spread = float(np.std(targets))
    if spread < 10.0 * np.finfo(np.float64).eps:
        spread = 1.0
    return float(np.mean(targets)), spread


class _Likelihood:
    """scikit-learn's negative log marginal likelihood and its gradient, remembered.

    The fit runs L-BFGS-B from the initial length scale and from each restart, and every
    run evaluates the likelihood at the points it visits: one Cholesky factor and one
    n x n inverse each, most of a suggestion's time at 500 samples.  The paper's bounds
    are 5 % wide and the optimum mostly lies on one of them, so most runs end by
    evaluating that same bound; the values are deterministic, so each one is computed
    once per fit and handed out again (copied) when a later run asks for the same length
    scale, and the factor of the chosen one is the fitted factor (scikit-learn computes
    it once more).  The arithmetic is ``GaussianProcessRegressor.log_marginal_likelihood``'s,
    expression for expression (its identity matrix made once), so the runs take exactly
    the steps they take in scikit-learn.
    """

    def __init__(self, kernel: _FitMatern, points: FloatArray, targets: FloatArray, jitter: float):
        self._kernel = kernel
        self._points = points
        self._targets = targets[:, np.newaxis]
        self._jitter = jitter
        self._identity = np.eye(len(points))
        self._seen: dict[bytes, tuple[float, FloatArray, FloatArray | None]] = {}

    def __call__(self, theta: FloatArray) -> tuple[float, FloatArray]:
        key = np.asarray(theta, dtype=np.float64).tobytes()
        if key not in self._seen:
            self._seen[key] = self._evaluate(theta)
        value, gradient, _ = self._seen[key]
        return value, gradient.copy()

    def factor(self, theta: FloatArray) -> FloatArray | None:
        """The Cholesky factor computed at ``theta``, if it was evaluated and succeeded."""
        remembered = self._seen.get(np.asarray(theta, dtype=np.float64).tobytes())
        return None if remembered is None else remembered[2]

    def _evaluate(self, theta: FloatArray) -> tuple[float, FloatArray, FloatArray | None]:
        self._kernel.theta = theta
        K, K_gradient = self._kernel(self._points, eval_gradient=True)
        K[np.diag_indices_from(K)] += self._jitter
        try:
            L = cholesky(K, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            return math.inf, -np.zeros_like(theta), None
        alpha = cho_solve((L, True), self._targets, check_finite=False)
        log_likelihood_dims = -0.5 * np.einsum("ik,ik->k", self._targets, alpha)
        log_likelihood_dims -= np.log(np.diag(L)).sum()
        log_likelihood_dims -= K.shape[0] / 2 * np.log(2 * np.pi)
        log_likelihood = log_likelihood_dims.sum(axis=-1)
        inner_term = np.einsum("ik,jk->ijk", alpha, alpha)
        K_inv = cho_solve((L, True), self._identity, check_finite=False)
        inner_term -= K_inv[..., np.newaxis]
        gradient_dims = 0.5 * np.einsum("ijl,jik->kl", inner_term, K_gradient)
        gradient = gradient_dims.sum(axis=-1)
        return -float(log_likelihood), -np.array(gradient, dtype=np.float64), L


def _fitted_factor(
    points: FloatArray,
    standardised: FloatArray,
    *,
    settings: LearningSettings,
    jitter: float,
    random_state: np.random.RandomState,
) -> tuple[float, FloatArray, FloatArray]:
    """Length scale, lower Cholesky factor and weights as ``GaussianProcessRegressor.fit``
    computes them (its steps in its order, restarts drawn from ``random_state`` as it
    draws them); raises ``LinAlgError`` where it does, on the final factor."""
    low, high = settings.length_scale_bounds
    kernel = _FitMatern(
        length_scale=settings.length_scale,
        length_scale_bounds="fixed" if low == high else (low, high),
        nu=settings.nu,
    )
    likelihood = _Likelihood(kernel, points, standardised, jitter)
    if kernel.n_dims > 0:
        bounds = kernel.bounds
        optima = [_lbfgs(likelihood, kernel.theta, bounds)]
        for _ in range(settings.n_restarts):
            optima.append(
                _lbfgs(likelihood, random_state.uniform(bounds[:, 0], bounds[:, 1]), bounds)
            )
        kernel.theta = optima[int(np.argmin([value for _, value in optima]))][0]
    factor = likelihood.factor(kernel.theta)
    if factor is None:
        K = kernel.matrix(points)
        K[np.diag_indices_from(K)] += jitter
        factor = cholesky(K, lower=True, check_finite=False)
    weights = cho_solve((factor, True), standardised, check_finite=False)
    return float(kernel.length_scale), factor, weights


def _lbfgs(
    likelihood: _Likelihood, initial_theta: FloatArray, bounds: FloatArray
) -> tuple[FloatArray, float]:
    """One L-BFGS-B run, as the regressor's ``"fmin_l_bfgs_b"`` runs it."""
    outcome = minimize(likelihood, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds)
    return np.asarray(outcome.x, dtype=np.float64), float(outcome.fun)


def fit_posterior(
    points: FloatArray,
    targets: FloatArray,
    *,
    settings: LearningSettings,
    random_state: np.random.RandomState,
) -> Posterior:
    """Fit the length scale by marginal likelihood (bayes_opt's GP) and return the posterior.

    ``random_state`` draws the restarts of the fit, as the regressor's ``random_state``
    does in bayes_opt; it is advanced by every call.  The fit is scikit-learn's
    regressor's, step by step (``_fitted_factor``; ``tests/worker/test_learning.py``
    compares the two bit for bit).
    """
    jitters = (settings.alpha, *(j for j in JITTER_LADDER if j > settings.alpha))
    y_mean, y_std = _standardisation(targets)
    train = np.array(points, dtype=np.float64)
    standardised = (np.asarray(targets, dtype=np.float64) - y_mean) / y_std
    failure: np.linalg.LinAlgError | None = None
    for jitter in jitters:
        try:
            length_scale, factor, weights = _fitted_factor(
                train, standardised, settings=settings, jitter=jitter, random_state=random_state
            )
        except np.linalg.LinAlgError as error:
            failure = error
            continue
        return Posterior(
            train=train,
            weights=np.array(weights, dtype=np.float64).ravel(),
            chol=np.asfortranarray(factor, dtype=np.float64),
            length_scale=length_scale,
            nu=settings.nu,
            y_mean=y_mean,
            y_std=y_std,
        )
    raise ValueError(
        f"alpha: the kernel matrix of {len(points)} samples stays singular with a diagonal "
        f"of up to {jitters[-1]}"
    ) from failure


# --- the acquisition and its maximisation -------------------------------------------------


class Acquisition(Protocol):
    """What the maximiser needs: values of many points, value and gradient of one."""

    def values(self, points: FloatArray) -> FloatArray: ...

    def best(self, points: FloatArray) -> tuple[int, float]:
        """The first index of the highest value among ``points``, and that value."""
        ...

    def value_and_gradient(self, point: FloatArray) -> tuple[float, FloatArray]: ...


@dataclass(frozen=True)
class UpperConfidenceBound:
    """mean + kappa * std of the posterior (bayes_opt's ``UtilityFunction("ucb")``)."""

    posterior: Posterior
    kappa: float

    def values(self, points: FloatArray) -> FloatArray:
        mean, std = self.posterior.mean_std(points)
        return mean + self.kappa * std

    def best(self, points: FloatArray) -> tuple[int, float]:
        return self.posterior.best_ucb(points, self.kappa)

    def value_and_gradient(self, point: FloatArray) -> tuple[float, FloatArray]:
        mean, std, mean_grad, std_grad = self.posterior.mean_std_gradients(point)
        return mean + self.kappa * std, mean_grad + self.kappa * std_grad


def maximise_acquisition(
    acquisition: Acquisition,
    *,
    dims: int,
    rng: np.random.Generator,
    n_warmup: int,
    n_starts: int,
) -> FloatArray:
    """bayes_opt's ``acq_max`` on the unit cube: random points, then L-BFGS-B from random starts.

    The starts are fresh uniform points, not the best of the warm-up (that is how
    ``acq_max`` explores); a start only counts when L-BFGS-B reports success.
    """
    candidates = rng.random((n_warmup, dims))
    best_index, best_value = acquisition.best(candidates)
    best = candidates[best_index]
    starts = rng.random((n_starts, dims))

    def negated(x: FloatArray) -> tuple[float, FloatArray]:
        value, gradient = acquisition.value_and_gradient(x)
        return -value, -gradient

    bounds = [(0.0, 1.0)] * dims
    for start in starts:
        outcome = minimize(negated, start, jac=True, method="L-BFGS-B", bounds=bounds)
        if not outcome.success:
            continue
        value = -float(outcome.fun)
        if value >= best_value:
            best, best_value = np.asarray(outcome.x, dtype=np.float64), value
    clipped: FloatArray = np.clip(best, 0.0, 1.0)
    return clipped


def refine_around(
    acquisition: Acquisition,
    *,
    centre: FloatArray,
    incumbent: FloatArray,
    rng: np.random.Generator,
    n_steps: int,
    sigma: float,
) -> FloatArray:
    """The paper's extra local search: Gaussian steps around ``centre``, clipped to [0, 1].

    The first step of the highest acquisition replaces ``incumbent`` if strictly better,
    which is what the paper's sequential loop with ``>`` selects.
    """
    if n_steps == 0:
        return incumbent
    steps = np.clip(centre[None, :] + rng.normal(0.0, sigma, (n_steps, centre.size)), 0.0, 1.0)
    best_index, best_value = acquisition.best(steps)
    incumbent_value = float(acquisition.values(incumbent[None, :])[0])
    if best_value > incumbent_value:
        return np.asarray(steps[best_index], dtype=np.float64)
    return incumbent


# --- the learning loop -------------------------------------------------------------------


def _generators(
    seed: int | np.random.SeedSequence,
) -> tuple[np.random.Generator, np.random.RandomState]:
    """The search's Generator and the GP fit's RandomState, both from the caller's seed.

    ``generate_state`` does not mutate the SeedSequence (``spawn`` would), so passing the
    same sequence twice yields the same run, and the result does not depend on the process.
    scikit-learn only takes a ``RandomState``, hence the second generator.
    """
    if isinstance(seed, np.random.SeedSequence):
        sequence = seed
    elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        sequence = np.random.SeedSequence(int(seed))
    else:
        raise ValueError(f"seed must be a non-negative int or a numpy SeedSequence, got {seed!r}")
    words = sequence.generate_state(8, dtype=np.uint32)
    search = np.random.Generator(np.random.PCG64(words[:4]))
    fit = np.random.RandomState(np.random.MT19937(words[4:]))
    return search, fit


def _validate_x0(x0: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    array = np.asarray(x0, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"x0 must be a non-empty 1-D sequence, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0) or np.any(array > 1.0):
        raise ValueError("x0 must contain finite values in [0, 1]")
    return tuple(float(value) for value in array)


@cache
def _thread_pools() -> ThreadpoolController:
    """The BLAS/OpenMP pools of this process, looked up once (about 2 ms per lookup)."""
    return ThreadpoolController()


def suggest(
    samples: Sequence[Sample],
    *,
    settings: LearningSettings,
    rng: np.random.Generator,
    random_state: np.random.RandomState,
) -> tuple[float, ...]:
    """The next point to evaluate after ``samples`` (steps 1-3 of the module docstring).

    BLAS runs single-threaded here: every matrix is at most 30 x 30 (or 10,000 x 30), and
    on the shared 2-core machine OpenBLAS's second thread made a 4-parameter run of 6
    samples take 1.9 s instead of 0.17 s (waiting for a busy core at every tiny product).
    """
    with _thread_pools().limit(limits=1):
        return _suggest(samples, settings=settings, rng=rng, random_state=random_state)


def _suggest(
    samples: Sequence[Sample],
    *,
    settings: LearningSettings,
    rng: np.random.Generator,
    random_state: np.random.RandomState,
) -> tuple[float, ...]:
    points = np.array([sample.params for sample in samples], dtype=np.float64)
    targets = np.array([sample.fitness for sample in samples], dtype=np.float64)
    posterior = fit_posterior(points, targets, settings=settings, random_state=random_state)
    acquisition = UpperConfidenceBound(posterior, settings.kappa)
    dims = points.shape[1]
    choice = maximise_acquisition(
        acquisition, dims=dims, rng=rng, n_warmup=settings.n_warmup, n_starts=settings.n_starts
    )
    # The paper's best point: the latest sample of the highest fitness (its ``>=``).
    latest_best = len(targets) - 1 - int(np.argmax(targets[::-1]))
    choice = refine_around(
        acquisition,
        centre=points[latest_best],
        incumbent=choice,
        rng=rng,
        n_steps=settings.n_steps,
        sigma=settings.step_sigma,
    )
    return tuple(float(value) for value in choice)


def learn(
    objective: Objective,
    x0: Sequence[float] | np.ndarray,
    *,
    settings: LearningSettings,
    seed: int | np.random.SeedSequence,
) -> LearningResult:
    """Tune a robot's controller parameters, starting from its genome's own ``x0``.

    ``x0`` is always the first sample, evaluated exactly as given, so learning can never
    report a fitness below what the genome achieves untrained.  With
    ``settings.patience`` K it stops after K samples in a row that did not beat the best
    (so at the latest at ``budget``); the stop depends only on the samples, so the same
    seed still gives the same samples.  The objective receives a
    fresh float64 array each call (mutating it cannot corrupt the run) and must return a
    finite fitness; a non-finite value is a bug in the simulation wrapper (which maps
    unstable runs to 0), so it raises ``ValueError`` instead of being silently patched.
    """
    numerics.check()  # the same suggestions on every machine
    start = _validate_x0(x0)
    rng, random_state = _generators(seed)
    samples: list[Sample] = []
    simulation_seconds = 0.0
    optimizer_seconds = 0.0

    def evaluate(params: tuple[float, ...]) -> None:
        nonlocal simulation_seconds
        began = time.perf_counter()
        value = objective(np.array(params, dtype=np.float64))
        simulation_seconds += time.perf_counter() - began
        fitness = float(value)
        if not math.isfinite(fitness):
            raise ValueError(
                f"objective returned non-finite fitness {fitness!r} for sample {len(samples)}"
            )
        samples.append(Sample(params=params, fitness=fitness))

    evaluate(start)
    best_at = 0  # the earliest sample of the highest fitness so far
    while len(samples) < settings.budget:
        if settings.patience is not None and len(samples) - 1 - best_at >= settings.patience:
            break
        began = time.perf_counter()
        params = suggest(samples, settings=settings, rng=rng, random_state=random_state)
        optimizer_seconds += time.perf_counter() - began
        evaluate(params)
        if samples[-1].fitness > samples[best_at].fitness:
            best_at = len(samples) - 1

    best = samples[0]
    for sample in samples[1:]:
        if sample.fitness > best.fitness:
            best = sample
    return LearningResult(
        best_fitness=best.fitness,
        best_params=best.params,
        samples=tuple(samples),
        simulation_seconds=simulation_seconds,
        optimizer_seconds=optimizer_seconds,
    )
