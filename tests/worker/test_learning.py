"""Tests of ``worker.learning`` on cheap synthetic objectives.

Measured when these tests were written (skopt 0.10.2, default settings, budget 30):
BO improved on x0 in 24 of 24 runs of ``test_bo_improves_on_x0_in_most_cases`` (8 seeds
x 3 objectives in 6 dimensions); the test asserts at least 20 of 24.  In an offline sweep
over 10 seeds x 3 objectives in 2, 6, 12 and 20 dimensions, BO's mean best fitness beat
random search with the same budget in every cell, and n_candidates 1000, 2000 and 5000
were indistinguishable within seed noise (250 was somewhat worse in 6 and 12 dimensions).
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

from worker import learning
from worker.learning import (
    LearningResult,
    LearningSettings,
    Sample,
    bench_optimizer,
    learn,
)

REPO_ROOT = Path(__file__).resolve().parents[2]

Objective = Callable[[np.ndarray], float]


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


def small(budget: int = 6, n_candidates: int = 200) -> LearningSettings:
    return LearningSettings(budget=budget, n_candidates=n_candidates)


def sample_lists(result: LearningResult) -> list[tuple[tuple[float, ...], float]]:
    return [(sample.params, sample.fitness) for sample in result.samples]


# --- the pinned skopt / scikit-learn combination ---------------------------------------


def test_pinned_classes_run_end_to_end() -> None:
    """skopt's regressor with skopt's Matern must work; other pairings break in 0.10.2."""
    objective, x0 = problem(bump, 5, 0)
    result = learn(objective, x0, settings=LearningSettings(budget=8), seed=0)
    assert len(result.samples) == 8
    assert len({sample.params for sample in result.samples}) == 8


def test_gp_is_fixed_noise_free_and_never_optimised() -> None:
    built = learning._build_optimizer(3, LearningSettings(), 1, 2)
    regressor = built.base_estimator_
    assert type(regressor) is GaussianProcessRegressor
    assert type(regressor.kernel) is Matern
    assert regressor.kernel.n_dims == 0  # no free hyperparameter to optimise
    assert regressor.optimizer is None
    assert regressor.noise is None
    assert built.acq_func == "LCB"
    assert built.acq_optimizer == "sampling"
    assert built.n_points == LearningSettings().n_candidates

    rng = np.random.default_rng(0)
    for _ in range(4):
        x = [float(v) for v in rng.random(3)]
        built.tell(x, -float(sum(x)))
    fitted = built.models[-1]
    # A WhiteKernel would turn the kernel into a Sum; a fitted scale would change it.
    assert type(fitted.kernel_) is Matern
    assert fitted.kernel_.length_scale == 0.2
    assert fitted.kernel_.nu == 2.5
    assert len(built.models) == 1


def test_pinned_classes_support_the_gradient_interface() -> None:
    """What skopt's L-BFGS acquisition needs; scikit-learn's GP/Matern lack it in 0.10.2."""
    regressor = learning._build_optimizer(2, LearningSettings(), 0, 0).base_estimator_
    rng = np.random.default_rng(0)
    inputs = rng.random((5, 2))
    regressor.fit(inputs, np.sin(inputs.sum(axis=1)))
    mean, std, mean_grad, std_grad = regressor.predict(
        rng.random((1, 2)), return_std=True, return_mean_grad=True, return_std_grad=True
    )
    assert np.all(np.isfinite([*mean, *std, *mean_grad, *std_grad]))
    assert mean_grad.shape == std_grad.shape == (2,)


# --- the first sample and the best ---------------------------------------------------------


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


def test_objective_mutating_its_argument_does_not_corrupt_samples() -> None:
    def objective(x: np.ndarray) -> float:
        value = float(np.sum(x))
        x[:] = 7.0
        return value

    result = learn(objective, [0.2, 0.4], settings=small(), seed=0)
    for sample in result.samples:
        assert all(0.0 <= value <= 1.0 for value in sample.params)
        assert sample.fitness == pytest.approx(sum(sample.params))


@settings(
    max_examples=15,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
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

    result = learn(objective, x0, settings=small(budget=budget, n_candidates=50), seed=seed)
    fitnesses = [sample.fitness for sample in result.samples]
    assert len(result.samples) == budget
    assert result.best_fitness >= result.samples[0].fitness
    assert result.best_fitness == max(fitnesses)
    earliest = fitnesses.index(max(fitnesses))
    assert result.best_params == result.samples[earliest].params


def test_budget_one_evaluates_once_without_optimizer(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_optimizer(*args: object, **kwargs: object) -> None:
        raise AssertionError("the optimizer must not be built for budget 1")

    monkeypatch.setattr(learning, "Optimizer", no_optimizer)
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


def test_results_are_plain_python_floats() -> None:
    def objective(x: np.ndarray) -> float:
        return np.float64(np.sum(x))  # a numpy scalar, as simulations often return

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
        "from worker.learning import LearningSettings, _benchmark_objective, learn\n"
        "r = learn(_benchmark_objective, [0.1, 0.7, 0.4], seed=11,\n"
        "          settings=LearningSettings(budget=6, n_candidates=200))\n"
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
    here = learn(learning._benchmark_objective, [0.1, 0.7, 0.4], settings=small(), seed=11)
    assert sample_lists(here) == other


# --- search quality --------------------------------------------------------------------------


def test_bo_improves_on_x0_in_most_cases() -> None:
    improved = 0
    runs = 0
    for make in (bump, multimodal, plateau):
        for seed in range(8):
            objective, x0 = problem(make, 6, seed)
            result = learn(objective, x0, settings=LearningSettings(), seed=seed)
            improved += result.best_fitness > result.samples[0].fitness
            runs += 1
    assert runs == 24
    assert improved >= 20  # measured 24/24


def test_gp_drives_the_search_beyond_random_search() -> None:
    """Catches a sign error (minimising fitness) or a GP that never takes over."""
    bo_best: list[float] = []
    random_best: list[float] = []
    for seed in range(6):
        objective, x0 = problem(bump, 2, seed)
        result = learn(objective, x0, settings=LearningSettings(budget=15), seed=seed)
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
        ("nu", -2.5),
        ("nu", math.nan),
        ("alpha", 0.0),
        ("alpha", math.inf),
        ("n_candidates", 0),
        ("n_candidates", 10.5),
    ],
)
def test_settings_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        LearningSettings(**{field: value})  # type: ignore[arg-type]


def test_settings_are_keyword_only_frozen_and_normalised() -> None:
    with pytest.raises(TypeError):
        LearningSettings(30)  # type: ignore[call-arg]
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


def test_bench_optimizer_reports_per_sample_cost() -> None:
    report = bench_optimizer(dims=3, budget=4, seed=1)
    assert set(report) >= {"dims", "budget", "optimizer_seconds", "optimizer_seconds_per_sample"}
    assert report["dims"] == 3.0
    assert report["budget"] == 4.0
    assert report["optimizer_seconds"] > 0.0
    assert report["optimizer_seconds_per_sample"] == pytest.approx(report["optimizer_seconds"] / 4)
    assert all(type(value) is float for value in report.values())
