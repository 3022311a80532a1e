"""The study design: a TOML file or a preset, validated whole with the field named."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from robofarm.experiments.design import (
    STUDY_PRESETS,
    StudyDesign,
    StudyError,
    design_of,
    factor_keys,
    parse_design,
    read_design,
    study_preset,
)

TOML = """
name = "tiny"
preset = "quick"
seeds = [1, 2]

[base]
generations = 1

[factors]
survivor_selection = ["elitist", "generational"]
learning_budget = [5, 1]
"""


def _design(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "tiny",
        "preset": "quick",
        "seeds": [1, 2],
        "base": {"generations": 1},
        "factors": {"survivor_selection": ["elitist", "generational"], "learning_budget": [5, 1]},
    }
    data.update(changes)
    return data


def test_toml_file_gives_every_combination_times_every_seed(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TOML)
    design = read_design(str(path))
    assert [c.label for c in design.conditions] == [
        "survivor_selection=elitist, learning_budget=5",
        "survivor_selection=elitist, learning_budget=1",
        "survivor_selection=generational, learning_budget=5",
        "survivor_selection=generational, learning_budget=1",
    ]
    runs = design.runs()
    assert len(runs) == 8
    assert [(r.condition.label.split(", ")[1], r.seed) for r in runs[:2]] == [
        ("learning_budget=5", 1),
        ("learning_budget=5", 2),
    ]
    last = runs[-1].config
    assert (last.survivor_selection, last.learning_budget, last.seed) == ("generational", 1, 2)
    assert last.generations == 1 and last.population_size == 12  # base over the quick preset


def test_paper_study_preset_is_the_papers_2x2_with_12_seeds() -> None:
    design = study_preset("paper-study")
    runs = design.runs()
    assert len(runs) == 48
    assert design.seeds == tuple(range(1, 13))
    assert {(r.config.survivor_selection, r.config.learning_budget) for r in runs} == {
        ("elitist", 30),
        ("elitist", 1),
        ("generational", 30),
        ("generational", 1),
    }
    assert all(r.config.max_evaluations == 1_000_000 for r in runs)
    assert set(STUDY_PRESETS) == {"paper-study", "paper-reduced"}


def test_reduced_preset_keeps_the_papers_budget_rule_equal_evaluations() -> None:
    runs = study_preset("paper-reduced").runs()
    assert len(runs) == 32
    last = {
        (r.config.survivor_selection, r.config.learning_budget): r.config.last_generation
        for r in runs
    }
    # equal function evaluations: 30 times the generations without learning
    assert last == {
        ("elitist", 30): 6,
        ("generational", 30): 6,
        ("elitist", 1): 180,
        ("generational", 1): 180,
    }
    spent = {r.config.evaluations_after(r.config.last_generation) for r in runs}
    assert max(spent) - min(spent) == 6 * 30 - 6  # only the initial populations differ


@pytest.mark.parametrize(
    ("changes", "field", "words"),
    [
        ({"factors": {"learning_budget": [5, 0]}}, "factors.learning_budget", "level 0"),
        (
            {"factors": {"survivor_selection": ["elitist", "best"]}},
            "factors.survivor_selection",
            "best",
        ),
        ({"factors": {"learning_budget": []}}, "factors.learning_budget", "non-empty"),
        ({"factors": {"learning_budget": [5, 5]}}, "factors.learning_budget", "differ"),
        ({"factors": {"seed": [1, 2]}}, "factors.seed", "seeds"),
        ({"factors": {"no_such_key": [1, 2]}}, "factors.no_such_key", "no such config key"),
        ({"base": {"population_size": 1}}, "base.population_size", "greater than"),
        (
            {"base": {"generations": 1}, "factors": {"generations": [1, 2]}},
            "factors.generations",
            "[base]",
        ),
        ({"base": {"seed": 3}}, "base.seed", "seeds"),
        ({"factors": {"terrain": ["flat" * 60, "rough"]}}, "factors", "over 200 characters"),
        ({"seeds": []}, "seeds", "non-empty"),
        ({"seeds": [1, -1]}, "seeds", "-1"),
        ({"seeds": [1, 1]}, "seeds", "differ"),
        ({"name": ""}, "name", "non-empty"),
        ({"preset": "huge"}, "preset", "huge"),
        ({"colour": "red"}, "colour", "unknown key"),
    ],
)
def test_bad_designs_name_the_field(changes: dict[str, Any], field: str, words: str) -> None:
    with pytest.raises(StudyError) as caught:
        parse_design(_design(**changes))
    assert caught.value.field == field
    assert words in str(caught.value)
    assert str(caught.value).startswith(f"{field}: ")


def test_a_file_error_names_the_file_and_the_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(TOML.replace("[5, 1]", "[5, 0]"))
    with pytest.raises(StudyError, match=r"bad\.toml: factors\.learning_budget: level 0"):
        read_design(str(path))
    path.write_text("name = ")
    with pytest.raises(StudyError, match=r"bad\.toml: not valid TOML"):
        read_design(str(path))
    with pytest.raises(StudyError, match="cannot read"):
        read_design(str(tmp_path / "missing.toml"))


def test_design_round_trips_through_its_json_with_the_factors_order() -> None:
    data = _design(factors={"learning_budget": [5, 1], "survivor_selection": ["elitist"]})
    design = parse_design(data)
    stored = design.to_json()
    assert [item["name"] for item in stored["factors"]] == ["learning_budget", "survivor_selection"]
    assert design_of(stored) == design
    assert factor_keys([stored, {"factors": [{"name": "terrain", "levels": ["flat"]}]}]) == [
        "learning_budget",
        "survivor_selection",
        "terrain",
    ]


def test_design_refuses_no_seeds_directly() -> None:
    with pytest.raises(ValueError, match="seeds"):
        StudyDesign(name="x", preset="quick", seeds=())
