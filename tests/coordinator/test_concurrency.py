"""How many runs one coordinator drives at once: a fixed number, or sized from the farm."""

from __future__ import annotations

import pytest

from robofarm.coordinator.concurrency import (
    AUTO_MAX_RUNS,
    RunsAtOnce,
    parse_concurrent_runs,
    tasks_per_generation,
)


def test_auto_and_whole_numbers_parse_and_the_rest_is_refused_naming_the_rule() -> None:
    assert parse_concurrent_runs("auto") is None
    assert parse_concurrent_runs(" AUTO ") is None
    assert parse_concurrent_runs("3") == 3
    for bad in ("0", "-2", "two", "1.5"):
        with pytest.raises(ValueError, match="auto or a whole number >= 1"):
            parse_concurrent_runs(bad)


def test_a_fixed_number_claims_up_to_it_whatever_the_farm() -> None:
    runs = RunsAtOnce(fixed=2)
    assert runs.room(driving=[], cpus=1)
    assert runs.room(driving=[200], cpus=1)
    assert not runs.room(driving=[1, 1], cpus=1000)
    with pytest.raises(ValueError, match="fixed"):
        RunsAtOnce(fixed=0)


@pytest.mark.parametrize(
    ("cpus", "expected"), [(2, 1), (33, 1), (34, 2), (64, 2), (256, 8), (4096, 16)]
)
def test_auto_claims_runs_until_their_generations_hold_6_tasks_per_cpu(
    cpus: int, expected: int
) -> None:
    runs = RunsAtOnce(fixed=None)
    driving: list[int] = []
    while runs.room(driving=driving, cpus=cpus):
        driving.append(200)
    assert len(driving) == expected == runs.expected(tasks=200, cpus=cpus)
    assert len(driving) <= AUTO_MAX_RUNS


def test_auto_always_drives_one_run_however_large() -> None:
    assert RunsAtOnce(fixed=None).room(driving=[], cpus=1)
    assert not RunsAtOnce(fixed=None).room(driving=[10_000], cpus=1)


def test_a_run_s_tasks_per_generation_are_its_offspring() -> None:
    assert tasks_per_generation({"offspring_size": 200, "population_size": 100}) == 200
    assert tasks_per_generation({"population_size": 7}) == 7
    assert tasks_per_generation({"offspring_size": "x"}) == 1
