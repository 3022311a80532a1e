import pytest

from robofarm.coordinator.config import ConfigError, RunConfig, build_config, parse_value


def test_paper_defaults_match_design() -> None:
    c = RunConfig()
    assert (c.population_size, c.offspring_size, c.tournament_size) == (200, 200, 20)
    assert c.learning_budget == 30 and c.survivor_selection == "elitist"
    assert c.physics == "paper" and c.duration == 30.0 and c.max_evaluations == 1_000_000
    assert c.inheritance == "darwinian"
    assert c.mutation.sigma == 0.1 and c.mutation.max_changed == 3


def test_evaluation_budget_gives_the_papers_generation_counts() -> None:
    # main.py:308 and :107-117: int(1e6 / (30 x 200)) = 166, generations 0..166
    learning = build_config()
    assert learning.budget_rule == "paper"
    assert learning.last_generation == 166  # 167 populations counting the initial one
    assert learning.evaluations_after(166) == 167 * 30 * 200 == 1_002_000
    no_learning = build_config(overrides={"learning_budget": 1})
    assert no_learning.last_generation == 5000


def test_strict_budget_rule_of_runs_recorded_before_stops_within_the_budget() -> None:
    learning = build_config(overrides={"budget_rule": "strict"})
    assert learning.last_generation == 165
    assert learning.evaluations_after(165) == 166 * 30 * 200
    no_learning = build_config(overrides={"budget_rule": "strict", "learning_budget": 1})
    assert no_learning.last_generation == 4999
    assert no_learning.evaluations_after(4999) == 1_000_000


def test_terrain_is_a_physics_option_and_v1_has_only_its_corridor() -> None:
    assert build_config(overrides={"terrain": "flat"}).terrain == "flat"
    with pytest.raises(ConfigError, match="terrain"):
        build_config(overrides={"physics": "paper-v1", "terrain": "flat"})
    with pytest.raises(ConfigError, match="terrain"):
        build_config(overrides={"terrain": "ice"})


def test_generations_budget_and_the_tighter_of_two() -> None:
    c = build_config(overrides={"generations": 10, "max_evaluations": None})
    assert c.last_generation == 10
    both = build_config(overrides={"generations": 500})
    assert both.last_generation == 166


def test_quick_preset_is_small_and_overridable_key_by_key() -> None:
    q = build_config(preset="quick", overrides={"population_size": 6, "mutation.sigma": 0.2})
    assert q.population_size == 6 and q.physics == "fast" and q.mutation.sigma == 0.2
    assert q.offspring_size == 12


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"population_size": 1}, "population_size: Input should be greater than or equal to 2"),
        ({"survivor_selection": "steady"}, "survivor_selection: Input should be 'elitist'"),
        ({"mutation.p_add": 0.9}, "mutation: p_add + p_remove + p_toggle_phase must be 1"),
        ({"colour": "red"}, "colour: no such config key"),
        ({"mutation.bogus": 1}, "mutation.bogus: no such config key"),
        ({"max_evaluations": None}, "set max_evaluations or generations"),
        ({"learning_budget": 0}, "learning_budget: Input should be greater than or equal to 1"),
        (
            {"survivor_selection": "generational", "offspring_size": 100},
            "generational selection needs offspring_size >= population_size",
        ),
        ({"max_evaluations": 10}, "max_evaluations (10) is below the initial population"),
    ],
)
def test_invalid_values_are_refused_with_the_field_path(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        build_config(overrides=overrides)
    assert message in str(caught.value)


def test_unknown_preset_and_set_values() -> None:
    with pytest.raises(ConfigError, match="preset: must be one of paper, quick"):
        build_config(preset="huge")
    assert parse_value("12") == 12 and parse_value("null") is None
    assert parse_value("elitist") == "elitist" and parse_value("0.5") == 0.5


def test_each_broken_rule_is_an_issue_with_its_path() -> None:
    with pytest.raises(ConfigError) as caught:
        build_config(overrides={"population_size": 1, "mutation.sigma": 2, "colour": "red"})
    issues = caught.value.issues
    assert sorted(issue.path for issue in issues) == [
        ("colour",),
        ("mutation", "sigma"),
        ("population_size",),
    ]
    assert str(caught.value) == "; ".join(str(issue) for issue in issues)
    assert {issue.path[-1]: issue.kind for issue in issues}["population_size"] == (
        "greater_than_equal"
    )
    with pytest.raises(ConfigError) as between:
        build_config(overrides={"max_evaluations": None})
    assert [(i.path, i.message) for i in between.value.issues] == [
        ((), "set max_evaluations or generations (the run's budget)")
    ]


def test_building_a_config_leaves_the_callers_overrides_alone() -> None:
    overrides = {"mutation": {"sigma": 0.2}, "mutation.p_add": 0.5, "mutation.p_remove": 0.4}
    config = build_config(overrides=overrides)
    assert overrides["mutation"] == {"sigma": 0.2}
    assert (config.mutation.sigma, config.mutation.p_add) == (0.2, 0.5)
