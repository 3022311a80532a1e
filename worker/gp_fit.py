"""The marginal-likelihood fit of the learner's Gaussian process, bayes_opt's: scikit-learn's
regressor step by step (its likelihood expression for expression, its restarts as it draws
them), with the work it repeats done once, so that every suggestion stays the same to the
last bit."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky
from scipy.optimize import minimize
from scipy.spatial.distance import pdist, squareform
from skopt.learning.gaussian_process.kernels import Matern

from robofarm.worker.kernels import SUPPORTED_NU
from robofarm.worker.posterior import Posterior

if TYPE_CHECKING:
    from robofarm.worker.learning import LearningSettings

FloatArray = NDArray[np.float64]
JITTER_LADDER = (1e-10, 1e-8, 1e-6, 1e-4)
"""Diagonal jitters tried in turn when the kernel matrix is not positive definite."""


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
