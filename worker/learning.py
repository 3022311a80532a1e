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
its matrix and gradient once per pair (``gp_fit._FitMatern``): the same numbers, bit for bit.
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

* the fit's L-BFGS-B runs share their likelihood values (``gp_fit._Likelihood``: most runs
  end on the same bound of the length scale), the chosen length scale's factor is the
  fitted one (scikit-learn factors it again), and the kernel matrix and gradient are
  computed once per pair (``_FitMatern``, bit for bit skopt's);
* a batch's best point (``posterior.Posterior.best_ucb``) gets exact values only where an upper
  bound can still beat the best exact value: the bounds come from single-precision
  distances and exponentials with a proven margin (``single_kernels``; a third of the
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
from functools import cache
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from threadpoolctl import ThreadpoolController

from robofarm.worker import numerics
from robofarm.worker.gp_fit import fit_posterior
from robofarm.worker.kernels import SUPPORTED_NU
from robofarm.worker.posterior import Posterior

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


# --- the Gaussian process: kernels (worker.kernels), posterior (worker.posterior), fit
# (worker.gp_fit) ----------------------------------------------------------------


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
