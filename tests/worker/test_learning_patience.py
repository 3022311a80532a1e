"""Early stopping (``LearningSettings.patience``, the budget study): learning stops after K
samples in a row without a new best, no later than ``budget``; without patience nothing
changes; the same seed still gives the same samples."""

from __future__ import annotations

import numpy as np
import pytest

from robofarm.worker.learning import LearningResult, LearningSettings, learn
from robofarm.worker.task import TaskRequest, hingeless_result


def _settings(budget: int, patience: int | None) -> LearningSettings:
    return LearningSettings(budget=budget, n_warmup=200, n_steps=200, patience=patience)


def _pairs(result: LearningResult) -> list[tuple[tuple[float, ...], float]]:
    return [(s.params, s.fitness) for s in result.samples]


def _stalls(fitnesses: list[float]) -> int:
    """Samples since the earliest best, as the stop rule counts them."""
    best = int(np.argmax(fitnesses))
    return len(fitnesses) - 1 - best


def test_a_flat_objective_stops_after_patience_samples() -> None:
    # Nothing ever beats x0: x0, then exactly K samples without a new best.
    result = learn(lambda x: 1.0, [0.5, 0.5], settings=_settings(40, 3), seed=0)
    assert len(result.samples) == 4
    assert result.best_params == (0.5, 0.5)


def test_it_stops_only_after_k_in_a_row_and_is_deterministic() -> None:
    def objective(x: np.ndarray) -> float:
        return float(-np.sum((x - 0.3) ** 2))

    first = learn(objective, [0.9, 0.9, 0.9], settings=_settings(25, 2), seed=4)
    again = learn(objective, [0.9, 0.9, 0.9], settings=_settings(25, 2), seed=4)
    assert _pairs(first) == _pairs(again)
    fitnesses = [s.fitness for s in first.samples]
    assert len(fitnesses) < 25
    assert _stalls(fitnesses) == 2  # stopped at the K-th sample without a new best
    # Before the stop, no prefix had K samples in a row without a new best.
    for end in range(1, len(fitnesses)):
        assert _stalls(fitnesses[:end]) < 2


def test_patience_does_not_change_the_samples_it_keeps() -> None:
    def objective(x: np.ndarray) -> float:
        return float(np.sin(5 * x[0]) + x[1])

    full = learn(objective, [0.1, 0.1], settings=_settings(12, None), seed=7)
    early = learn(objective, [0.1, 0.1], settings=_settings(12, 2), seed=7)
    assert 1 < len(early.samples) < len(full.samples) == 12
    assert _pairs(early) == _pairs(full)[: len(early.samples)]


def test_patience_is_checked() -> None:
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="patience"):
            LearningSettings(patience=bad)  # type: ignore[arg-type]
    assert LearningSettings().patience is None


def test_a_hingeless_robot_is_charged_what_learning_would_stop_at() -> None:
    request = TaskRequest(
        robot_id=0,
        genome="{}",
        physics="fast",
        duration=1.0,
        learning_budget=30,
        seed=0,
        patience=4,
    )
    result = hingeless_result(request, ())
    assert result.evaluations == len(result.samples) == 5
    no_patience = hingeless_result(TaskRequest(**{**_fields(request), "patience": None}), ())
    assert no_patience.evaluations == len(no_patience.samples) == 30


def _fields(request: TaskRequest) -> dict[str, object]:
    return {name: getattr(request, name) for name in TaskRequest.__slots__}
