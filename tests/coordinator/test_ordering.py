"""Longest predicted first: the prediction, the order, and results that never depend on it."""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm import db, robot
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.ordering import (
    Parent,
    built_size,
    dispatch_order,
    predicted_seconds,
)
from robofarm.coordinator.runner import Coordinator
from robofarm.worker.task import TaskRequest, TaskResult
from tests.conftest import TINY


def test_a_child_is_predicted_as_its_parent_s_time_scaled_by_its_body() -> None:
    parents = [Parent(size=4, wall_seconds=2.0), Parent(size=2, wall_seconds=3.0)]
    assert predicted_seconds([6, 1], parents) == [3.0, 1.5]


def test_robots_without_a_measured_parent_cost_the_median_seconds_per_module() -> None:
    parents = [
        Parent(size=2, wall_seconds=2.0),  # 1 s a module
        Parent(size=1, wall_seconds=3.0),  # 3 s a module
        Parent(size=4, wall_seconds=8.0),  # 2 s a module: the median
        None,
        Parent(size=3, wall_seconds=None),  # failed before it was timed
    ]
    assert predicted_seconds([2, 1, 4, 5, 3], parents) == [2.0, 3.0, 8.0, 10.0, 6.0]


def test_without_any_measured_parent_the_size_orders_the_robots() -> None:
    assert predicted_seconds([3, 7, 1], [None, None, None]) == [3.0, 7.0, 1.0]


def test_mismatched_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="parents"):
        predicted_seconds([1, 2], [None])


def test_longest_first_ties_keep_breeding_order_and_as_bred_keeps_it_all() -> None:
    predicted = [1.0, 5.0, 2.0, 5.0]
    assert dispatch_order(predicted, "longest-first") == [1, 3, 2, 0]
    assert dispatch_order(predicted, "as-bred") == [0, 1, 2, 3]


def test_an_unknown_order_is_refused_naming_it() -> None:
    with pytest.raises(ValueError, match="dispatch_order"):
        dispatch_order([1.0], "shortest-first")  # type: ignore[arg-type]


@given(st.lists(st.floats(min_value=0, max_value=1e6, allow_nan=False), max_size=60))
def test_longest_first_is_a_permutation_in_non_increasing_prediction(
    predicted: list[float],
) -> None:
    order = dispatch_order(predicted, "longest-first")
    assert sorted(order) == list(range(len(predicted)))
    shown = [predicted[i] for i in order]
    assert shown == sorted(predicted, reverse=True)


def test_built_size_counts_only_simulated_modules() -> None:
    genome = robot.random_genome(np.random.default_rng(3), robot.RandomGenomeSettings())
    assert built_size(genome) == robot.develop(genome).size >= 1


class RecordingDispatcher:
    """Evaluates for real and keeps each generation's requests in the order given."""

    def __init__(self) -> None:
        self.batches: list[list[TaskRequest]] = []
        self._local = LocalDispatcher()

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        self.batches.append(list(requests))
        yield from self._local.run(requests, stop=stop)

    def close(self) -> None:
        return None


def test_the_order_changes_the_dispatch_and_never_the_database(sqlite_url: str) -> None:
    engine = db.make_engine(sqlite_url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(
        preset="quick", overrides={**TINY, "population_size": 6, "offspring_size": 6, "seed": 4}
    )
    ids = []
    with sessions() as session:
        for _ in range(2):
            ids.append(db.create_run(session, config=config.model_dump(mode="json"), seed=4))
        session.commit()
    longest, bred = RecordingDispatcher(), RecordingDispatcher()
    Coordinator(sessions=sessions, dispatcher=longest, order="longest-first").run(ids[0])
    Coordinator(sessions=sessions, dispatcher=bred, order="as-bred").run(ids[1])
    with sessions() as session:
        assert db.dump_run(session, ids[0]) == db.dump_run(session, ids[1])
        rows = {
            r.robot_id: r for g in range(3) for r in db.robots_of_generation(session, ids[0], g)
        }
    # As bred is robot-id order; longest first follows the prediction made from the
    # parents' measured times, so some generation differs from breeding order.
    for batch in bred.batches:
        assert [r.robot_id for r in batch] == sorted(r.robot_id for r in batch)
    assert any(
        [r.robot_id for r in batch] != sorted(r.robot_id for r in batch)
        for batch in longest.batches
    )
    for batch in longest.batches[1:]:
        sizes = [built_size(robot.loads(r.genome)) for r in batch]
        parents = []
        for r in batch:
            parent = rows[rows[r.robot_id].parent_id]  # type: ignore[index]
            parents.append(
                Parent(
                    size=built_size(robot.loads(parent.genome)), wall_seconds=parent.wall_seconds
                )
            )
        predicted = predicted_seconds(sizes, parents)
        assert predicted == sorted(predicted, reverse=True)
    engine.dispose()
