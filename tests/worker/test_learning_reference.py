"""The learner's suggestions against recorded ones, and its shortcuts against the plain path.

``learning_reference.json`` holds every sample of three learning runs as the learner of
commit 49a5135 made them, before the fit remembered its likelihood values and the random
batches were screened (``tests/worker/learning_reference.py`` says how they were made);
``learning_reference_500.json`` one run of 500 samples.  A difference in one suggestion
would move every later one, so whole runs are compared, to 1e-9.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robofarm.worker.learning import LearningSettings, UpperConfidenceBound, fit_posterior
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
