"""Per-robot Bayesian optimisation of controller parameters (scikit-optimize).

Every newborn robot tunes its (amplitude, phase) pairs, all in [0, 1], with a small
budget of objective evaluations (30 in de Bruin et al.); its fitness is the best sample.
The configuration follows the paper: a noise-free Gaussian process with a Matérn 5/2
kernel whose length scale is fixed at 0.2, and the upper confidence bound with kappa 3 as
acquisition. skopt minimises, so it is given the *negated* fitness and ``acq_func="LCB"``:
``LCB(-f) = -(mu_f + kappa * sigma_f) = -UCB(f)``.

Why this exact set of classes
-----------------------------
With scikit-optimize 0.10.2 and scikit-learn 1.9 only skopt's own
``skopt.learning.GaussianProcessRegressor`` combined with skopt's own
``skopt.learning.gaussian_process.kernels.Matern`` supports skopt's L-BFGS acquisition
optimiser: scikit-learn's regressor rejects ``predict(..., return_mean_grad=True)``
(TypeError) and scikit-learn's Matern has no ``gradient_x`` (AttributeError).  With the
``"sampling"`` optimiser used here every pairing happens to run, but pinning the working
pair keeps the option of switching back, and skopt's regressor relies on private
scikit-learn attributes, so ``tests/worker/test_learning.py`` runs ``learn`` end to end
with these classes and exercises their gradient interface.

Why ``normalize_y=True`` and no ConstantKernel
---------------------------------------------
The GP prior has unit variance while fitness is a speed whose scale depends on the
simulation (and is often exactly 0).  Without standardising the targets, ``kappa * sigma``
(about 3) would dwarf every difference in the mean and UCB would degenerate into pure
variance seeking; a fixed ConstantKernel would only hard-code one guess of the fitness
scale.  Standardising makes the acquisition invariant to the fitness unit; it is also
what the ``bayes_opt`` library's GP does by default.  Zero-variance targets (all robots
motionless) are safe: scikit-learn replaces a zero standard deviation by 1.  The kernel
has no free hyperparameter and the regressor is built with ``optimizer=None``, so no
marginal-likelihood optimisation ever runs when skopt refits the GP on each ``tell``.

Why random-candidate acquisition and its size
---------------------------------------------
skopt's default acquisition optimiser (10,000 sampled points, then L-BFGS from the best
5) costs about 67 ms per sample in 20 dimensions over 30 samples.  With
``acq_optimizer="sampling"`` the acquisition is evaluated on ``n_candidates`` fresh
uniform points per step.  Most of that cost is skopt's pure-Python ``Space.rvs`` and
``Space.transform`` of the candidates (GP fit and prediction are under a tenth), so it
grows linearly with ``n_candidates * dims``; building the optimizer adds about 20 ms per
run (scipy distributions frozen per dimension), i.e. 0.7 ms per sample.  Optimizer
seconds per sample, 20 dimensions, 30 samples (``python -m worker.learning``: best of 3
runs of ``bench_optimizer``, one thread, shared 2-core machine):

    ============  =========
    n_candidates  ms/sample
    ============  =========
    250           3.8
    500           4.6
    1000          6.3
    2000          9.9
    5000          21.1
    10000         41.9
    ============  =========

The lead's budget is about 10 ms per sample (optimizer time <= 5 % of a 0.2-0.4 s fast
simulation).  2000 sits right at that limit with no headroom on a loaded machine.  Search
quality barely depends on the count in that range: over 10 seeds x 3 synthetic objectives
in 2, 6, 12 and 20 dimensions, 1000, 2000 and 5000 candidates gave the same mean best
fitness within seed noise (all above random search), while 250 was somewhat
worse in 6 and 12 dimensions.  The default is therefore 1000 (6.3 ms per sample, about
1.5-3 % of a fast simulation).

Reproducibility: every random choice (the candidates, duplicate avoidance) comes from one
``numpy.random.RandomState`` whose seed is derived from ``seed`` through a
``numpy.random.SeedSequence``; the global numpy RNG is never touched.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from skopt import Optimizer
from skopt.learning import GaussianProcessRegressor
from skopt.learning.gaussian_process.kernels import Matern

__all__ = [
    "LearningResult",
    "LearningSettings",
    "Sample",
    "bench_optimizer",
    "learn",
]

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
    """Knobs of one robot's learning run.

    Numbers are stored as plain ``int``/``float`` (numpy scalars are converted) so that
    settings compare, hash and serialise identically whatever the caller passed in.
    """

    budget: int = 30
    """Objective evaluations including x0; 1 means no learning at all."""
    kappa: float = 3.0
    """UCB exploration weight (paper: 3)."""
    length_scale: float = 0.2
    """Fixed Matérn length scale in the unit-cube parameter space (paper: 0.2)."""
    nu: float = 2.5
    """Matérn smoothness (paper: 5/2); ``inf`` gives the squared exponential kernel."""
    alpha: float = 1e-10
    """Diagonal jitter: the simulation is deterministic, this only keeps Cholesky stable."""
    n_candidates: int = 1000
    """Random points the acquisition is evaluated on per step (see module docstring)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "budget", _require_int("budget", self.budget, 1))
        object.__setattr__(self, "kappa", _require_positive_float("kappa", self.kappa))
        object.__setattr__(
            self, "length_scale", _require_positive_float("length_scale", self.length_scale)
        )
        object.__setattr__(self, "nu", _require_positive_float("nu", self.nu, allow_inf=True))
        object.__setattr__(self, "alpha", _require_positive_float("alpha", self.alpha))
        object.__setattr__(self, "n_candidates", _require_int("n_candidates", self.n_candidates, 1))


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


def _seed_words(seed: int | np.random.SeedSequence) -> tuple[int, int]:
    """Two independent 32-bit seeds (optimizer, regressor) from the caller's seed.

    ``generate_state`` does not mutate the SeedSequence, so passing the same sequence
    twice yields the same run, and the result does not depend on the process.
    """
    if isinstance(seed, np.random.SeedSequence):
        sequence = seed
    elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        sequence = np.random.SeedSequence(int(seed))
    else:
        raise ValueError(f"seed must be a non-negative int or a numpy SeedSequence, got {seed!r}")
    words = sequence.generate_state(2, dtype=np.uint32)
    return int(words[0]), int(words[1])


def _validate_x0(x0: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    array = np.asarray(x0, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"x0 must be a non-empty 1-D sequence, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0) or np.any(array > 1.0):
        raise ValueError("x0 must contain finite values in [0, 1]")
    return tuple(float(value) for value in array)


def _build_optimizer(
    dims: int, settings: LearningSettings, optimizer_seed: int, regressor_seed: int
) -> Any:
    """The paper's GP-UCB expressed as an skopt ``Optimizer`` (see module docstring).

    ``n_initial_points=1`` because x0 is told first: from the second sample on the GP
    chooses.  ``model_queue_size=1`` keeps only the current GP instead of one per step.
    """
    kernel = Matern(
        length_scale=settings.length_scale,
        length_scale_bounds="fixed",
        nu=settings.nu,
    )
    regressor = GaussianProcessRegressor(
        kernel=kernel,
        alpha=settings.alpha,
        optimizer=None,
        n_restarts_optimizer=0,
        normalize_y=True,
        noise=None,
        random_state=regressor_seed,
    )
    return Optimizer(
        [(0.0, 1.0)] * dims,
        base_estimator=regressor,
        n_initial_points=1,
        acq_func="LCB",
        acq_optimizer="sampling",
        acq_func_kwargs={"kappa": settings.kappa},
        acq_optimizer_kwargs={"n_points": settings.n_candidates},
        random_state=optimizer_seed,
        model_queue_size=1,
    )


def learn(
    objective: Objective,
    x0: Sequence[float] | np.ndarray,
    *,
    settings: LearningSettings,
    seed: int | np.random.SeedSequence,
) -> LearningResult:
    """Tune a robot's controller parameters, starting from its genome's own ``x0``.

    ``x0`` is always the first sample, evaluated exactly as given, so learning can never
    report a fitness below what the genome achieves untrained.  The objective receives a
    fresh float64 array each call (mutating it cannot corrupt the run) and must return a
    finite fitness; a non-finite value is a bug in the simulation wrapper (which maps
    unstable runs to 0), so it raises ``ValueError`` instead of being silently patched.
    """
    start = _validate_x0(x0)
    optimizer_seed, regressor_seed = _seed_words(seed)
    samples: list[Sample] = []
    simulation_seconds = 0.0
    optimizer_seconds = 0.0

    def evaluate(params: tuple[float, ...]) -> float:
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
        return fitness

    first_fitness = evaluate(start)
    if settings.budget > 1:
        began = time.perf_counter()
        optimizer = _build_optimizer(len(start), settings, optimizer_seed, regressor_seed)
        optimizer.tell(list(start), -first_fitness)
        optimizer_seconds += time.perf_counter() - began
        for index in range(1, settings.budget):
            began = time.perf_counter()
            params = tuple(float(value) for value in optimizer.ask())
            optimizer_seconds += time.perf_counter() - began
            fitness = evaluate(params)
            # The last observation would only refit a GP nobody asks again.
            if index < settings.budget - 1:
                began = time.perf_counter()
                optimizer.tell(list(params), -fitness)
                optimizer_seconds += time.perf_counter() - began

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


def _benchmark_objective(x: np.ndarray) -> float:
    """Smooth, multimodal, non-negative and essentially free to evaluate."""
    return float(np.mean(1.0 + np.sin(3.0 * np.pi * x) * np.cos(2.0 * np.pi * x**2)))


def bench_optimizer(
    dims: int = 20,
    budget: int = 30,
    seed: int = 0,
    *,
    n_candidates: int | None = None,
) -> dict[str, float]:
    """Optimiser overhead of one learning run, isolated from any simulation cost.

    The objective is negligible, so ``optimizer_seconds`` is what ``learn`` adds on top
    of the physics; compare ``optimizer_seconds_per_sample`` with the simulation's cost.
    """
    dims = _require_int("dims", dims, 1)
    if n_candidates is None:
        settings = LearningSettings(budget=budget)
    else:
        settings = LearningSettings(budget=budget, n_candidates=n_candidates)
    x0 = np.random.default_rng(seed).random(dims)
    result = learn(_benchmark_objective, x0, settings=settings, seed=seed)
    return {
        "dims": float(dims),
        "budget": float(settings.budget),
        "n_candidates": float(settings.n_candidates),
        "optimizer_seconds": result.optimizer_seconds,
        "optimizer_seconds_per_sample": result.optimizer_seconds / settings.budget,
    }


if __name__ == "__main__":
    for candidates in (250, 500, 1000, 2000, 5000, 10000):
        per_sample = min(
            bench_optimizer(seed=repeat, n_candidates=candidates)["optimizer_seconds_per_sample"]
            for repeat in range(3)
        )
        print(f"n_candidates={candidates:>6}  {per_sample * 1e3:6.2f} ms/sample")
