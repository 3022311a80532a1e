"""Grouping runs into conditions by the config keys that differ between them."""

from __future__ import annotations

from robofarm.analysis import (
    config_order,
    group_conditions,
    load_dataset,
    shared_config,
    varying_keys,
)
from robofarm.analysis.conditions import flatten_config
from tests.analysis.conftest import LABELS, make_run


def test_the_study_groups_into_exactly_its_conditions(study_url: str) -> None:
    conditions = group_conditions(load_dataset(study_url).runs)
    assert [c.label for c in conditions] == list(LABELS)
    assert [c.run_ids for c in conditions] == [(1, 2), (3, 4)]
    assert conditions[0].keys == ("survivor_selection", "learning_budget")
    assert conditions[1].values == ("generational", 2)


def test_runs_differing_only_in_seed_are_one_condition() -> None:
    runs = [make_run(i, {"seed": i, "learning_budget": 30}) for i in (1, 2, 3)]
    (only,) = group_conditions(runs)
    assert only.label == "all runs" and only.run_ids == (1, 2, 3)
    assert varying_keys(runs) == ()
    assert shared_config(runs) == {"learning_budget": 30}


def test_numbers_order_numerically_and_nested_keys_are_dotted() -> None:
    runs = [
        make_run(1, {"learning_budget": 30, "mutation": {"sigma": 0.1}}),
        make_run(2, {"learning_budget": 5, "mutation": {"sigma": 0.1}}),
        make_run(3, {"learning_budget": 5, "mutation": {"sigma": 0.2}}),
        make_run(4, {"learning_budget": 5.0, "mutation": {"sigma": 0.2}}),  # 5 == 5.0
    ]
    conditions = group_conditions(runs)
    assert [c.label for c in conditions] == [
        "learning_budget=5, mutation.sigma=0.1",
        "learning_budget=5, mutation.sigma=0.2",
        "learning_budget=30, mutation.sigma=0.1",
    ]
    assert [c.run_ids for c in conditions] == [(2,), (3, 4), (1,)]


def test_a_key_missing_from_some_runs_is_a_condition_of_its_own() -> None:
    runs = [make_run(1, {"inheritance": "lamarckian"}), make_run(2, {})]
    assert [c.label for c in group_conditions(runs)] == [
        "inheritance=lamarckian",
        "inheritance=(unset)",
    ]


def test_flatten_config_keeps_the_config_order() -> None:
    flat = flatten_config({"b": 1, "mutation": {"sigma": 0.1, "p_add": 0.45}, "a": None})
    assert list(flat) == ["b", "mutation.sigma", "mutation.p_add", "a"]


def test_keys_follow_run_config_whatever_order_the_database_kept() -> None:
    # PostgreSQL's jsonb hands keys back sorted by length: the labels must not change.
    runs = [
        make_run(1, {"learning_budget": 1, "survivor_selection": "elitist", "zeta": 1}),
        make_run(2, {"zeta": 2, "survivor_selection": "generational", "learning_budget": 30}),
    ]
    assert varying_keys(runs) == ("survivor_selection", "learning_budget", "zeta")
    assert config_order(["zeta", "alpha", "mutation.sigma", "seed"]) == [
        "seed",
        "mutation.sigma",
        "alpha",
        "zeta",
    ]
