"""The replay of a real run on a simulated farm: without guesses it is list scheduling of
each generation in turn; with them, more of the farm's time goes to robots that count."""

from __future__ import annotations

import numpy as np
import pytest

from robofarm.bench.farm import simulate_generation
from robofarm.bench.replay import FinishedRun, Replay, finished_run, replay
from robofarm.coordinator.ordering import dispatch_order


@pytest.fixture(scope="module")
def run() -> FinishedRun:
    return finished_run(selection="elitist", quick=True, seed=0)


def _pairs(seed: int) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    measured = rng.lognormal(0.0, 0.3, 400)
    predicted = measured * rng.lognormal(0.0, 0.25, 400)
    return list(zip(predicted.tolist(), measured.tolist(), strict=True))


def test_without_guesses_a_replay_is_each_generation_list_scheduled_in_turn(
    run: FinishedRun,
) -> None:
    pairs, workers, round_trip = _pairs(1), 13, 0.01
    got = replay(run, workers=workers, pairs=pairs, round_trip=round_trip, speculate=False, seed=4)
    # The same draws as the replay makes: one (predicted, measured) pair per robot id.
    drawn = np.random.default_rng(4).integers(0, len(pairs), size=max(run.requests) + 1)
    busy = wall = 0.0
    for generation in range(1, len(run.states) - 1):
        ids = [r.robot_id for r in run.born[generation]]
        order = dispatch_order([pairs[int(drawn[i])][0] for i in ids], "longest-first")
        durations = [pairs[int(drawn[ids[i]])][1] for i in order]
        wall += simulate_generation(durations, workers, round_trip)
        busy += sum(durations)
    assert got.busy_share == pytest.approx(busy / (workers * wall), rel=1e-9)
    assert (got.guesses, got.right, got.wasted_share) == (0, 0, 0.0)


def test_guesses_fill_the_tail_with_robots_that_count(run: FinishedRun) -> None:
    pairs = _pairs(2)

    def replays(speculate: bool) -> list[Replay]:
        return [
            replay(run, workers=13, pairs=pairs, round_trip=0.01, speculate=speculate, seed=k)
            for k in range(3)
        ]

    without, guessed = replays(False), replays(True)
    gain = np.mean([r.busy_share for r in guessed]) - np.mean([r.busy_share for r in without])
    assert gain > 0.02
    for r in guessed:
        assert 0 < r.right <= r.guesses
        assert 0.0 <= r.wasted_share < 0.2
        assert r.busy_share <= 1.0


def test_a_replay_needs_a_finished_run_of_three_generations(run: FinishedRun) -> None:
    with pytest.raises(ValueError, match="workers"):
        replay(run, workers=0, pairs=_pairs(0), round_trip=0.0, speculate=True, seed=0)
