"""The learner's suggestions against recorded ones, and its shortcuts against the plain path.

``learning_reference.json`` holds every sample of three learning runs as the learner of
commit 49a5135 made them, before the fit remembered its likelihood values and the random
batches were screened (``tests/worker/learning_reference.py`` says how they were made);
``learning_reference_500.json`` one run of 500 samples.  A difference in one suggestion
would move every later one, so whole runs are compared, to 1e-9.

The recordings hold for the float64 ``exp`` they were made with, libm's, which numpy uses
on a CPU without AVX-512.  With AVX-512 numpy has an ``exp`` of its own, different in the
last bit for a few per cent of arguments, which L-BFGS-B on the acquisition amplifies to
8e-6 by the 6th sample of the 20-parameter run (and to 1 later); so robofarm keeps numpy
off those loops on every machine (``robofarm.worker.numerics``), and the recordings hold on
an AVX-512 CPU too (checked on an AMD EPYC).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from robofarm.bench.learn import benchmark_objective
from robofarm.worker import kernels
from robofarm.worker.learning import (
    LearningSettings,
    Posterior,
    UpperConfidenceBound,
    fit_posterior,
)
from robofarm.worker.posterior import FIRST_EXACT
from tests.worker.learning_reference import LONG_REFERENCE, REFERENCE, run_case

TOLERANCE = 1e-9


def cases(path: Path) -> list[dict[str, Any]]:
    loaded: list[dict[str, Any]] = json.loads(path.read_text())["cases"]
    return loaded


def max_difference(case: dict[str, Any]) -> float:
    """The largest difference of any parameter of any sample from the recorded run."""
    samples = run_case(case["objective"], case["dims"], case["budget"], case["seed"])
    expected = np.array(case["samples"], dtype=np.float64)
    return float(np.max(np.abs(np.array(samples) - expected)))


@pytest.mark.parametrize(
    "case", cases(REFERENCE), ids=lambda c: f"{c['objective']}-{c['dims']}d-{c['budget']}"
)
def test_suggestions_equal_the_recorded_ones(case: dict[str, Any]) -> None:
    assert max_difference(case) <= TOLERANCE


@pytest.mark.slow
def test_500_suggestions_equal_the_recorded_ones() -> None:
    (case,) = cases(LONG_REFERENCE)
    assert max_difference(case) <= TOLERANCE


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    samples=st.integers(2, 40),
    dims=st.integers(1, 4),
    candidates=st.integers(1, 300),
    near=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_screened_best_is_the_best_of_all_values(
    samples: int, dims: int, candidates: int, near: bool, seed: int
) -> None:
    """``best`` finds what the argmax of every value finds, spread out or crowded (steps
    around a sample, where the bounds are loose and most points are computed exactly)."""
    rng = np.random.default_rng(seed)
    points = rng.random((samples, dims))
    targets = np.sin(5.0 * points.sum(axis=1)) + rng.normal(0.0, 0.1, samples)
    posterior = fit_posterior(
        points, targets, settings=LearningSettings(), random_state=np.random.RandomState(0)
    )
    acquisition = UpperConfidenceBound(posterior, 3.0)
    if near:
        batch = np.clip(points[0] + rng.normal(0.0, 1e-3, (candidates, dims)), 0.0, 1.0)
    else:
        batch = rng.random((candidates, dims))
    values = acquisition.values(batch)
    index, value = acquisition.best(batch)
    scale = 1e-12 * max(1.0, float(np.max(np.abs(values))))
    assert value == pytest.approx(float(np.max(values)), abs=scale)
    assert values[index] == pytest.approx(float(np.max(values)), abs=scale)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    samples=st.integers(1, 60),
    dims=st.integers(1, 20),
    candidates=st.integers(1, 700),
    nu=st.sampled_from([0.5, 1.5, 2.5, math.inf]),
    length_scale=st.sampled_from([1e-3, 0.05, 0.2, 3.0]),
    near=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_single_precision_kernel_bounds_hold(
    samples: int, dims: int, candidates: int, nu: float, length_scale: float, near: bool, seed: int
) -> None:
    """Every exact kernel value lies within the single-precision bounds' margins, for every
    smoothness, far and crowded batches (steps around a sample, whose distances cancel)."""
    rng = np.random.default_rng(seed)
    train = rng.random((samples, dims))
    if near:
        batch = np.clip(train[0] + rng.normal(0.0, 1e-3, (candidates, dims)), 0.0, 1.0)
        batch[0] = train[0]
    else:
        batch = rng.random((candidates, dims))
    operands = kernels.single_operands(batch, train, length_scale, nu)
    assert operands is not None
    upper, lower = kernels.single_kernels(operands, slice(0, candidates), nu)
    exact = kernels.matern(cdist(batch / length_scale, train / length_scale), nu)
    error, tiny = kernels.KERNEL_ERROR, kernels.TINY
    assert np.all(exact <= upper * (1.0 + error) + tiny)
    assert np.all(exact >= lower * (1.0 - error) - tiny)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    samples=st.integers(2, 200),
    dims=st.integers(1, 8),
    nu=st.sampled_from([0.5, 1.5, 2.5, math.inf]),
    near=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_screening_bounds_are_above_every_exact_value(
    samples: int, dims: int, nu: float, near: bool, seed: int
) -> None:
    """The single-precision bounds of mean + kappa std are above the exact values (within
    the slack the screening allows for the exact path's own rounding)."""
    rng = np.random.default_rng(seed)
    points = rng.random((samples, dims))
    targets = np.sin(5.0 * points.sum(axis=1)) + rng.normal(0.0, 0.1, samples)
    posterior = fit_posterior(
        points, targets, settings=LearningSettings(nu=nu), random_state=np.random.RandomState(0)
    )
    if near:
        batch = np.clip(points[0] + rng.normal(0.0, 1e-3, (300, dims)), 0.0, 1.0)
    else:
        batch = rng.random((300, dims))
    upper = posterior._screening_bounds(batch, 3.0)
    assert upper is not None
    values = UpperConfidenceBound(posterior, 3.0).values(batch)
    assert np.all(upper >= values - 1e-12 * posterior.y_std)


def test_screening_leaves_few_exact_values_at_500_samples(monkeypatch: pytest.MonkeyPatch) -> None:
    """On the recorded 500-sample run both batches' bounds exclude all but the first
    points computed exactly: the margins are far below the gaps between the best point
    and the rest."""
    (case,) = cases(LONG_REFERENCE)
    points = np.array(case["samples"], dtype=np.float64)
    targets = np.array([benchmark_objective(point) for point in points])
    posterior = fit_posterior(
        points, targets, settings=LearningSettings(), random_state=np.random.RandomState(0)
    )
    exact: list[int] = []
    plain_std = Posterior._std

    def counted_std(self: Posterior, cross: np.ndarray) -> np.ndarray:
        exact.append(len(cross))
        return plain_std(self, cross)

    monkeypatch.setattr(Posterior, "_std", counted_std)
    rng = np.random.default_rng(7)
    centre = points[int(np.argmax(targets))]
    for batch in (
        rng.random((10_000, points.shape[1])),
        np.clip(centre + rng.normal(0.0, 1e-3, (10_000, points.shape[1])), 0.0, 1.0),
    ):
        exact.clear()
        UpperConfidenceBound(posterior, 3.0).best(batch)
        assert sum(exact) <= 2 * FIRST_EXACT


def test_screening_falls_back_to_double_precision_beyond_float32() -> None:
    """A length scale that float32 cannot hold the scaled distances of uses the exact
    kernel's bounds, with the same best point."""
    rng = np.random.default_rng(3)
    points = rng.random((8, 2))
    posterior = fit_posterior(
        points,
        np.sin(points.sum(axis=1)),
        settings=LearningSettings(length_scale=1e-17, length_scale_bounds=(1e-17, 1e-17)),
        random_state=np.random.RandomState(0),
    )
    batch = rng.random((50, 2))
    assert posterior._screening_bounds(batch, 3.0) is None
    huge = dataclasses.replace(posterior, weights=np.full(8, 1e31), length_scale=0.2)
    assert huge._screening_bounds(batch, 3.0) is None
    values = UpperConfidenceBound(posterior, 3.0).values(batch)
    index, value = UpperConfidenceBound(posterior, 3.0).best(batch)
    assert index == int(np.argmax(values))
    assert value == pytest.approx(float(np.max(values)), abs=1e-12)
