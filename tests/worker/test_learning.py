"""Tests of ``worker.learning`` on cheap synthetic objectives.

The GP and its acquisition are checked piece by piece against scikit-learn / skopt (the
posterior), finite differences (its gradient) and functions whose maximum is known (the
maximiser, the paper's Gaussian steps); the loop end to end for determinism, bounds, the
first sample and the budget.  Search-quality tests use fewer warm-up points and steps
than the paper's 10,000 so they stay fast; the default configuration runs end to end in
``test_default_settings_run_end_to_end``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from skopt.learning import GaussianProcessRegressor
from skopt.learning.gaussian_process.kernels import Matern

from robofarm.bench.learn import benchmark_objective
from robofarm.worker import gp_fit, learning
from robofarm.worker.learning import (
    LearningResult,
    LearningSettings,
    Posterior,
    Sample,
    UpperConfidenceBound,
    fit_posterior,
    learn,
    maximise_acquisition,
    refine_around,
)

REPO_ROOT = Path(__file__).resolve().parents[2]

Objective = Callable[[np.ndarray], float]
FloatArray = np.ndarray


def bump(center: np.ndarray) -> Objective:
    """Single smooth optimum; its width scales with the dimension so it is never flat."""

    def objective(x: np.ndarray) -> float:
        return float(np.exp(-np.mean((x - center) ** 2) / 0.05))

    return objective


def multimodal(center: np.ndarray) -> Objective:
    """Bump plus a ripple with several local optima per axis."""

    def objective(x: np.ndarray) -> float:
        ripple = np.mean(np.cos(3.0 * np.pi * (x - center))) ** 2
        return float(0.5 * np.exp(-np.mean((x - center) ** 2) / 0.05) + 0.5 * ripple)

    return objective


def plateau(center: np.ndarray) -> Objective:
    """Exactly zero over most of the cube, like robots that do not move."""

    def objective(x: np.ndarray) -> float:
        return float(max(0.0, 1.0 - 8.0 * np.mean((x - center) ** 2)))

    return objective


def problem(
    make: Callable[[np.ndarray], Objective], dims: int, seed: int
) -> tuple[Objective, np.ndarray]:
    rng = np.random.default_rng(1000 + seed)
    center = rng.random(dims)
    return make(center), rng.random(dims)


def small(budget: int = 6, points: int = 300) -> LearningSettings:
    """The paper's GP and acquisition with fewer random points and steps (fast)."""
    return LearningSettings(budget=budget, n_warmup=points, n_steps=points)


def sample_lists(result: LearningResult) -> list[tuple[tuple[float, ...], float]]:
    return [(sample.params, sample.fitness) for sample in result.samples]


def fitted(
    points: np.ndarray, targets: np.ndarray, chosen: LearningSettings | None = None
) -> Posterior:
    return fit_posterior(
        points,
        targets,
        settings=LearningSettings() if chosen is None else chosen,
        random_state=np.random.RandomState(0),
    )


class Quadratic:
    """A known acquisition: ``-|x - peak|^2``, maximal at ``peak`` clipped to the cube."""

    def __init__(self, peak: np.ndarray) -> None:
        self.peak = peak

    def values(self, points: FloatArray) -> FloatArray:
        return np.asarray(-np.sum((points - self.peak) ** 2, axis=1), dtype=np.float64)

    def best(self, points: FloatArray) -> tuple[int, float]:
        values = self.values(points)
        index = int(np.argmax(values))
        return index, float(values[index])

    def value_and_gradient(self, point: FloatArray) -> tuple[float, FloatArray]:
        offset = point - self.peak
        return -float(offset @ offset), -2.0 * offset


# --- the Gaussian process ---------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:Predicted variances smaller than 0")
@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5, math.inf])
def test_posterior_equals_the_regressors_prediction(nu: float) -> None:
    rng = np.random.default_rng(0)
    points = rng.random((12, 4))
    targets = 3.0 + 0.5 * np.sin(4.0 * points.sum(axis=1))
    chosen = LearningSettings(nu=nu)
    posterior = fitted(points, targets, chosen)
    reference = GaussianProcessRegressor(
        kernel=Matern(length_scale=posterior.length_scale, length_scale_bounds="fixed", nu=nu),
        alpha=chosen.alpha,
        normalize_y=True,
    ).fit(points, targets)
    queries = np.vstack([rng.random((50, 4)), points[:3]])
    mean, std = posterior.mean_std(queries)
    expected_mean, expected_std = reference.predict(queries, return_std=True)
    np.testing.assert_allclose(mean, expected_mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(std, expected_std, rtol=0, atol=1e-6)
    for query, m, s in zip(queries[:5], mean[:5], std[:5], strict=True):
        one_mean, one_std, _, _ = posterior.mean_std_gradients(query)
        assert one_mean == pytest.approx(m, abs=1e-12)
        assert one_std == pytest.approx(s, abs=1e-9)


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5, math.inf])
@pytest.mark.parametrize("length_scale", [1e-3, 0.2, 5.0])
def test_fit_kernel_is_skopts_bit_for_bit(nu: float, length_scale: float) -> None:
    """The fit's kernel matrix and gradient are skopt's Matérn's, the same numbers: the
    marginal likelihood's L-BFGS-B runs, which amplify any rounding, take its steps."""
    rng = np.random.default_rng(5)
    for samples, dims in ((1, 3), (2, 1), (40, 5), (120, 20)):
        points = rng.random((samples, dims))
        points[-1] = points[0]  # a repeated sample: a zero distance off the diagonal
        expected = Matern(length_scale=length_scale, nu=nu)(points, eval_gradient=True)
        kernel = gp_fit._FitMatern(length_scale=length_scale, nu=nu)
        got = kernel(points, eval_gradient=True)
        assert np.array_equal(got[0], expected[0])
        assert got[1].shape == expected[1].shape
        assert np.array_equal(got[1], expected[1])
        assert np.array_equal(kernel(points), Matern(length_scale=length_scale, nu=nu)(points))


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize(
    ("samples", "dims", "nu", "bounds", "crowd"),
    [
        (60, 6, 2.5, (0.19, 0.21), 1e-3),
        (250, 20, 2.5, (0.19, 0.21), 1e-3),
        (40, 3, 1.5, (0.05, 2.0), 1e-3),
        (40, 3, 0.5, (0.05, 2.0), 1e-3),
        (40, 3, math.inf, (0.05, 2.0), 0.1),
        (30, 4, 2.5, (0.2, 0.2), 1e-3),
    ],
)
def test_fit_is_the_regressors_bit_for_bit(
    samples: int, dims: int, nu: float, bounds: tuple[float, float], crowd: float
) -> None:
    """The fitted length scale, factor and weights are those of scikit-learn's regressor
    with skopt's kernel, restarts drawn from the same generator, for every smoothness,
    wide bounds (optima inside them) and a fixed length scale."""
    rng = np.random.default_rng(9)
    points = rng.random((samples, dims))
    points[samples // 2 :] = points[0] + rng.normal(0.0, crowd, (samples - samples // 2, dims))
    targets = np.sin(3.0 * points.sum(axis=1)) + 2.0
    chosen = LearningSettings(nu=nu, length_scale=0.2, length_scale_bounds=bounds)
    posterior = fitted(points, targets, chosen)
    fixed = bounds[0] == bounds[1]
    reference = GaussianProcessRegressor(
        kernel=Matern(length_scale=0.2, length_scale_bounds="fixed" if fixed else bounds, nu=nu),
        alpha=chosen.alpha,
        normalize_y=True,
        n_restarts_optimizer=chosen.n_restarts,
        random_state=np.random.RandomState(0),
    ).fit(points, targets)
    assert posterior.length_scale == float(reference.kernel_.length_scale)
    assert np.array_equal(posterior.chol, reference.L_)
    assert np.array_equal(posterior.weights, np.ravel(reference.alpha_))


@pytest.mark.parametrize("nu", [1.5, 2.5, math.inf])
def test_gradients_match_finite_differences(nu: float) -> None:
    rng = np.random.default_rng(1)
    points = rng.random((8, 3))
    posterior = fitted(points, np.cos(3.0 * points).sum(axis=1), LearningSettings(nu=nu))
    # Near the samples, where the posterior is steep, so a wrong sign or factor shows.
    query = points[0] + 0.05 * rng.standard_normal(3)
    _, _, mean_grad, std_grad = posterior.mean_std_gradients(query)
    step = 1e-6
    for axis in range(3):
        shift = np.zeros(3)
        shift[axis] = step
        high = posterior.mean_std((query + shift)[None, :])
        low = posterior.mean_std((query - shift)[None, :])
        assert mean_grad[axis] == pytest.approx((high[0][0] - low[0][0]) / (2 * step), rel=1e-4)
        assert std_grad[axis] == pytest.approx((high[1][0] - low[1][0]) / (2 * step), rel=1e-4)
    assert np.max(np.abs(mean_grad)) > 1e-3


def test_ucb_is_mean_plus_kappa_std_with_its_gradient() -> None:
    rng = np.random.default_rng(2)
    points = rng.random((6, 2))
    posterior = fitted(points, points[:, 0] - points[:, 1])
    acquisition = UpperConfidenceBound(posterior, 3.0)
    query = rng.random(2)
    mean, std, mean_grad, std_grad = posterior.mean_std_gradients(query)
    value, gradient = acquisition.value_and_gradient(query)
    assert value == pytest.approx(mean + 3.0 * std)
    np.testing.assert_allclose(gradient, mean_grad + 3.0 * std_grad)
    assert acquisition.values(query[None, :])[0] == pytest.approx(value)


def test_length_scale_is_fitted_within_its_bounds() -> None:
    """Smooth data pull the length scale up to 0.21, rough data down to 0.19; never out."""
    rng = np.random.default_rng(3)
    points = rng.random((25, 2))
    smooth = fitted(points, points.sum(axis=1))
    rough = fitted(points, np.sin(40.0 * points).sum(axis=1))
    assert smooth.length_scale == pytest.approx(0.21)
    assert rough.length_scale == pytest.approx(0.19)
    for posterior in (smooth, rough):
        assert 0.19 <= posterior.length_scale <= 0.21
    fixed = fitted(points, points.sum(axis=1), LearningSettings(length_scale_bounds=(0.2, 0.2)))
    assert fixed.length_scale == 0.2


def test_length_scale_stays_within_bounds_during_learning(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scales: list[float] = []
    original = learning.fit_posterior

    def recording(*args: object, **kwargs: object) -> Posterior:
        posterior = original(*args, **kwargs)  # type: ignore[arg-type]
        scales.append(posterior.length_scale)
        return posterior

    monkeypatch.setattr(learning, "fit_posterior", recording)
    for make in (bump, multimodal):
        objective, x0 = problem(make, 3, 0)
        learn(objective, x0, settings=small(budget=12), seed=0)
    assert len(scales) == 22
    assert all(0.19 <= scale <= 0.21 for scale in scales)
    assert len(set(scales)) > 1  # fitted, not fixed


def test_repeated_samples_fall_back_to_a_larger_diagonal() -> None:
    """With alpha 1e-100 two equal samples make K singular; the fit must not fail."""
    points = np.array([[0.5, 0.5], [0.5, 0.5], [0.1, 0.9]])
    posterior = fitted(points, np.array([1.0, 1.0, 0.0]))
    mean, std = posterior.mean_std(np.array([[0.5, 0.5], [0.9, 0.1]]))
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std))
    assert mean[0] == pytest.approx(1.0, abs=1e-6)


def test_zero_spread_targets_are_standardised_with_unit_scale() -> None:
    points = np.random.default_rng(4).random((5, 3))
    posterior = fitted(points, np.zeros(5))
    assert posterior.y_mean == 0.0
    assert posterior.y_std == 1.0


# --- the acquisition maximiser and the paper's steps ----------------------------------------


@pytest.mark.parametrize("dims", [1, 5, 20])
def test_maximiser_finds_a_known_interior_maximum(dims: int) -> None:
    peak = np.random.default_rng(dims).uniform(0.2, 0.8, dims)
    found = maximise_acquisition(
        Quadratic(peak), dims=dims, rng=np.random.default_rng(0), n_warmup=100, n_starts=3
    )
    # 100 random points alone land about 0.1 * sqrt(dims) away: this needs L-BFGS-B.
    np.testing.assert_allclose(found, peak, atol=1e-5)


def test_maximiser_stays_in_the_cube_for_a_maximum_outside() -> None:
    peak = np.array([1.5, -0.5, 0.3])
    found = maximise_acquisition(
        Quadratic(peak), dims=3, rng=np.random.default_rng(0), n_warmup=100, n_starts=2
    )
    assert np.all((found >= 0.0) & (found <= 1.0))
    np.testing.assert_allclose(found, [1.0, 0.0, 0.3], atol=1e-6)


def test_maximiser_without_starts_returns_the_best_random_point() -> None:
    peak = np.array([0.3, 0.6])
    found = maximise_acquisition(
        Quadratic(peak), dims=2, rng=np.random.default_rng(9), n_warmup=50, n_starts=0
    )
    candidates = np.random.default_rng(9).random((50, 2))
    best = candidates[np.argmax(-np.sum((candidates - peak) ** 2, axis=1))]
    np.testing.assert_array_equal(found, best)


def test_maximiser_clips_and_skips_failed_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """As ``acq_max``: a failed L-BFGS-B run never counts, a winner is clipped to the cube."""
    from scipy.optimize import OptimizeResult

    outcomes = iter(
        [
            OptimizeResult(x=np.array([5.0, 5.0]), fun=-1e9, success=False),
            OptimizeResult(x=np.array([1.0 + 1e-12, -1e-12]), fun=-1e6, success=True),
        ]
    )
    monkeypatch.setattr(learning, "minimize", lambda *args, **kwargs: next(outcomes))
    found = maximise_acquisition(
        Quadratic(np.array([0.5, 0.5])),
        dims=2,
        rng=np.random.default_rng(0),
        n_warmup=10,
        n_starts=2,
    )
    np.testing.assert_array_equal(found, [1.0, 0.0])


def test_maximiser_maximises_the_ucb_of_a_fitted_gp() -> None:
    rng = np.random.default_rng(5)
    points = rng.random((10, 2))
    acquisition = UpperConfidenceBound(fitted(points, np.sin(5.0 * points[:, 0])), 3.0)
    found = maximise_acquisition(acquisition, dims=2, rng=rng, n_warmup=1000, n_starts=10)
    grid = np.stack(np.meshgrid(*[np.linspace(0, 1, 201)] * 2), axis=-1).reshape(-1, 2)
    assert acquisition.values(found[None, :])[0] >= acquisition.values(grid).max() - 1e-9


def test_steps_replace_the_incumbent_only_when_better() -> None:
    centre = np.array([0.5, 0.5, 0.5])
    near = Quadratic(centre + 0.0005)
    far = np.array([0.9, 0.1, 0.9])
    moved = refine_around(
        near, centre=centre, incumbent=far, rng=np.random.default_rng(0), n_steps=500, sigma=1e-3
    )
    assert np.max(np.abs(moved - centre)) < 5e-3
    assert near.values(moved[None, :])[0] > near.values(far[None, :])[0]
    kept = refine_around(
        Quadratic(far),
        centre=centre,
        incumbent=far,
        rng=np.random.default_rng(0),
        n_steps=500,
        sigma=1e-3,
    )
    assert kept is far
    unchanged = refine_around(
        near, centre=centre, incumbent=far, rng=np.random.default_rng(0), n_steps=0, sigma=1e-3
    )
    assert unchanged is far


def test_steps_are_clipped_into_the_cube() -> None:
    corner = np.array([1.0, 0.0])
    beyond = Quadratic(np.array([2.0, -1.0]))
    moved = refine_around(
        beyond,
        centre=corner,
        incumbent=np.array([0.5, 0.5]),
        rng=np.random.default_rng(0),
        n_steps=200,
        sigma=1e-3,
    )
    np.testing.assert_array_equal(moved, corner)


# --- the loop: first sample, budget, bounds, best ------------------------------------------


def test_default_settings_run_end_to_end() -> None:
    objective, x0 = problem(bump, 5, 0)
    result = learn(objective, x0, settings=LearningSettings(budget=5), seed=0)
    assert len(result.samples) == 5
    assert len({sample.params for sample in result.samples}) == 5


def test_first_sample_is_x0_exactly() -> None:
    x0 = [0.123456789012345, 0.0, 1.0, 1 / 3]
    seen: list[np.ndarray] = []

    def objective(x: np.ndarray) -> float:
        seen.append(x.copy())
        return float(np.sum(np.sin(5.0 * x)))

    result = learn(objective, x0, settings=small(), seed=3)
    assert result.samples[0].params == tuple(x0)
    assert result.samples[0].fitness == objective(np.array(x0))
    assert seen[0].dtype == np.float64
    assert seen[0].tolist() == x0


def test_budget_one_evaluates_only_x0_without_a_gp(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_fit(*args: object, **kwargs: object) -> None:
        raise AssertionError("no GP may be fitted for budget 1")

    monkeypatch.setattr(learning, "fit_posterior", no_fit)
    calls: list[np.ndarray] = []

    def objective(x: np.ndarray) -> float:
        calls.append(x)
        return 0.25

    result = learn(objective, (0.5, 0.5), settings=LearningSettings(budget=1), seed=0)
    assert len(calls) == 1
    assert result.samples == (Sample(params=(0.5, 0.5), fitness=0.25),)
    assert result.best_fitness == 0.25
    assert result.best_params == (0.5, 0.5)
    assert result.optimizer_seconds == 0.0


def test_samples_stay_within_bounds_when_the_optimum_is_a_corner() -> None:
    """Fitness grows towards (1, 0, 1): L-BFGS-B and the steps both push against the bounds."""

    def objective(x: np.ndarray) -> float:
        assert np.all((x >= 0.0) & (x <= 1.0))
        return float(x[0] - x[1] + x[2])

    result = learn(objective, [0.9, 0.1, 0.9], settings=small(budget=12), seed=1)
    for sample in result.samples:
        assert all(0.0 <= value <= 1.0 for value in sample.params)
    assert any(value in (0.0, 1.0) for sample in result.samples for value in sample.params)


def test_objective_mutating_its_argument_does_not_corrupt_samples() -> None:
    def objective(x: np.ndarray) -> float:
        value = float(np.sum(x))
        x[:] = 7.0
        return value

    result = learn(objective, [0.2, 0.4], settings=small(), seed=0)
    for sample in result.samples:
        assert all(0.0 <= value <= 1.0 for value in sample.params)
        assert sample.fitness == pytest.approx(sum(sample.params))


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    x0=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4),
    seed=st.integers(0, 2**32 - 1),
    budget=st.integers(1, 4),
    constant_part=st.booleans(),
)
def test_best_is_max_never_below_first(
    x0: list[float], seed: int, budget: int, constant_part: bool
) -> None:
    def objective(x: np.ndarray) -> float:
        # Clipping creates exact ties, which must resolve to the earliest sample.
        value = float(np.sum(np.cos(4.0 * x)))
        return min(value, 0.5) if constant_part else value

    result = learn(objective, x0, settings=small(budget=budget, points=50), seed=seed)
    fitnesses = [sample.fitness for sample in result.samples]
    assert len(result.samples) == budget
    assert result.best_fitness >= result.samples[0].fitness
    assert result.best_fitness == max(fitnesses)
    earliest = fitnesses.index(max(fitnesses))
    assert result.best_params == result.samples[earliest].params
    for sample in result.samples:
        assert all(0.0 <= value <= 1.0 for value in sample.params)


def test_steps_centre_on_the_latest_of_equal_best_samples(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    centres: list[tuple[float, ...]] = []
    original = learning.refine_around

    def recording(acquisition: object, *, centre: np.ndarray, **kwargs: object) -> np.ndarray:
        centres.append(tuple(centre.tolist()))
        return original(acquisition, centre=centre, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(learning, "refine_around", recording)
    result = learn(lambda x: 0.0, [0.5, 0.5], settings=small(budget=4), seed=0)
    assert centres == [sample.params for sample in result.samples[:3]]


def test_results_are_plain_python_floats() -> None:
    def objective(x: np.ndarray) -> float:
        return np.float64(np.sum(x))  # type: ignore[return-value]

    result = learn(objective, np.array([0.3, 0.6, 0.9]), settings=small(), seed=5)
    values = [result.best_fitness, result.simulation_seconds, result.optimizer_seconds]
    values += list(result.best_params)
    for sample in result.samples:
        values.append(sample.fitness)
        values.extend(sample.params)
    assert all(type(value) is float for value in values)
    assert type(result.samples) is tuple
    assert all(type(sample.params) is tuple for sample in result.samples)


def test_timings_are_separated() -> None:
    import time

    def slow(x: np.ndarray) -> float:
        time.sleep(0.01)
        return float(x[0])

    result = learn(slow, [0.5], settings=small(budget=3), seed=0)
    assert result.simulation_seconds >= 0.03
    assert result.optimizer_seconds > 0.0


# --- reproducibility -----------------------------------------------------------------------


def test_same_seed_gives_identical_samples() -> None:
    objective, x0 = problem(multimodal, 4, 1)
    first = learn(objective, x0, settings=small(), seed=42)
    second = learn(objective, x0, settings=small(), seed=42)
    assert sample_lists(first) == sample_lists(second)

    sequence = np.random.SeedSequence(42)
    third = learn(objective, x0, settings=small(), seed=sequence)
    fourth = learn(objective, x0, settings=small(), seed=sequence)
    assert sample_lists(third) == sample_lists(fourth)
    assert sample_lists(third) == sample_lists(first)


def test_global_numpy_rng_is_neither_used_nor_disturbed() -> None:
    objective, x0 = problem(bump, 3, 2)
    np.random.seed(1)
    first = learn(objective, x0, settings=small(), seed=7)
    after_first = np.random.random()
    np.random.seed(2)
    second = learn(objective, x0, settings=small(), seed=7)
    np.random.seed(1)
    assert sample_lists(first) == sample_lists(second)
    assert np.random.random() == after_first


def test_different_seeds_give_different_samples() -> None:
    objective, x0 = problem(bump, 4, 1)
    runs = [sample_lists(learn(objective, x0, settings=small(), seed=s)) for s in range(3)]
    assert runs[0][0] == runs[1][0] == runs[2][0]  # x0 is not random
    assert runs[0][1:] != runs[1][1:]
    assert runs[1][1:] != runs[2][1:]
    assert runs[0][1:] != runs[2][1:]


def test_same_seed_gives_identical_samples_in_another_process() -> None:
    code = (
        "import json\n"
        "from robofarm.bench.learn import benchmark_objective\n"
        "from robofarm.worker.learning import LearningSettings, learn\n"
        "r = learn(benchmark_objective, [0.1, 0.7, 0.4], seed=11,\n"
        "          settings=LearningSettings(budget=6, n_warmup=300, n_steps=300))\n"
        "print(json.dumps([[list(s.params), s.fitness] for s in r.samples]))\n"
    )
    completed = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    other = [(tuple(params), fitness) for params, fitness in json.loads(completed.stdout)]
    here = learn(benchmark_objective, [0.1, 0.7, 0.4], settings=small(), seed=11)
    assert sample_lists(here) == other


# --- search quality --------------------------------------------------------------------------


def test_bo_improves_on_x0_in_most_cases() -> None:
    improved = 0
    runs = 0
    for make in (bump, multimodal, plateau):
        for seed in range(4):
            objective, x0 = problem(make, 6, seed)
            result = learn(objective, x0, settings=small(budget=12, points=500), seed=seed)
            improved += result.best_fitness > result.samples[0].fitness
            runs += 1
    assert runs == 12
    assert improved >= 10  # measured 11 of 12


def test_gp_drives_the_search_beyond_random_search() -> None:
    """Catches a sign error (minimising fitness) or a GP that never takes over."""
    bo_best: list[float] = []
    random_best: list[float] = []
    for seed in range(6):
        objective, x0 = problem(bump, 2, seed)
        result = learn(objective, x0, settings=small(budget=15, points=500), seed=seed)
        bo_best.append(result.best_fitness)
        points = np.random.default_rng(seed).random((14, 2))
        random_best.append(max([objective(x0), *(objective(p) for p in points)]))
    assert np.mean(bo_best) > np.mean(random_best)
    assert min(bo_best) > 0.9


# --- edge cases ------------------------------------------------------------------------------


def test_zero_variance_objective_does_not_crash() -> None:
    result = learn(lambda x: 0.0, [0.5] * 4, settings=small(budget=10), seed=0)
    assert [sample.fitness for sample in result.samples] == [0.0] * 10
    assert result.best_fitness == 0.0
    assert result.best_params == (0.5,) * 4
    assert len({sample.params for sample in result.samples}) == 10


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, 3])
def test_non_finite_fitness_raises_naming_the_sample(bad: float, index: int) -> None:
    calls = 0

    def objective(x: np.ndarray) -> float:
        nonlocal calls
        calls += 1
        return bad if calls == index + 1 else float(np.sum(x))

    with pytest.raises(ValueError, match=rf"sample {index}\b"):
        learn(objective, [0.2, 0.8], settings=small(), seed=0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("budget", 0),
        ("budget", 2.0),
        ("budget", True),
        ("kappa", 0.0),
        ("kappa", -1.0),
        ("kappa", math.nan),
        ("kappa", math.inf),
        ("length_scale", 0.0),
        ("length_scale", "0.2"),
        ("length_scale", 0.3),  # outside the default bounds
        ("length_scale_bounds", (0.19,)),
        ("length_scale_bounds", [0.19, 0.21]),
        ("length_scale_bounds", (0.0, 0.21)),
        ("length_scale_bounds", (0.21, 0.19)),
        ("nu", -2.5),
        ("nu", math.nan),
        ("nu", 2.0),
        ("alpha", 0.0),
        ("alpha", math.inf),
        ("n_restarts", -1),
        ("n_warmup", 0),
        ("n_warmup", 10.5),
        ("n_starts", -1),
        ("n_steps", -1),
        ("step_sigma", 0.0),
    ],
)
def test_settings_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        LearningSettings(**{field: value})  # type: ignore[arg-type]


def test_defaults_are_the_papers() -> None:
    paper = LearningSettings()
    assert (paper.budget, paper.kappa, paper.nu, paper.alpha) == (30, 3.0, 2.5, 1e-100)
    assert (paper.length_scale, paper.length_scale_bounds) == (0.2, (0.19, 0.21))
    assert (paper.n_restarts, paper.n_warmup, paper.n_starts) == (5, 10_000, 10)
    assert (paper.n_steps, paper.step_sigma) == (10_000, 0.001)


def test_settings_are_keyword_only_frozen_and_normalised() -> None:
    with pytest.raises(TypeError):
        LearningSettings(30)  # type: ignore[misc]
    converted = LearningSettings(budget=np.int64(5), kappa=np.float32(2.0), nu=math.inf)  # type: ignore[arg-type]
    assert type(converted.budget) is int
    assert type(converted.kappa) is float
    assert converted == LearningSettings(budget=5, kappa=2.0, nu=math.inf)
    with pytest.raises(AttributeError):
        converted.budget = 3  # type: ignore[misc]


@pytest.mark.parametrize("x0", [[], [0.5, 1.5], [-0.1], [math.nan], [[0.5, 0.5]]])
def test_invalid_x0_is_rejected(x0: object) -> None:
    with pytest.raises(ValueError, match="x0"):
        learn(lambda x: 0.0, x0, settings=small(), seed=0)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [-1, 1.5, True, None])
def test_invalid_seed_is_rejected(seed: object) -> None:
    with pytest.raises(ValueError, match="seed"):
        learn(lambda x: 0.0, [0.5], settings=small(), seed=seed)  # type: ignore[arg-type]
