"""The farm's limits on a new run: the body size cap, population, budget and duration,
and one budget at a time; stored runs are not held to them."""

from __future__ import annotations

import pytest

from robofarm.coordinator.config import PRESET_OVERRIDES, ConfigError, RunConfig, build_config
from robofarm.coordinator.limits import Limits


def _issue_paths(error: ConfigError) -> list[tuple[str | int, ...]]:
    return [issue.path for issue in error.issues]


def test_a_max_size_over_the_body_size_cap_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match=r"max_size: must be at most 20, the body size cap"):
        build_config(preset="quick", overrides={"min_initial_size": 21, "max_size": 25})
    # A stored run of an older version keeps loading: limits are for new runs.
    stored = {**PRESET_OVERRIDES["quick"], "min_initial_size": 21, "max_size": 25}
    assert RunConfig.model_validate(stored).max_size == 25


def test_population_budget_and_duration_limits() -> None:
    small = Limits(max_population=12, max_evaluations=100, max_duration=8.0)
    with pytest.raises(ConfigError) as caught:
        build_config(preset="quick", overrides={"population_size": 13}, limits=small)
    assert ("population_size",) in _issue_paths(caught.value)
    with pytest.raises(ConfigError, match=r"duration: must be at most 8 s"):
        build_config(preset="quick", overrides={"duration": 9}, limits=small)
    with pytest.raises(ConfigError, match=r"generations: the run would use 300 function"):
        build_config(preset="quick", limits=small)  # 12 robots x 5 samples x 5 populations
    assert build_config(preset="quick", overrides={"generations": 0}, limits=small)


def test_the_default_limits_take_the_papers_runs() -> None:
    assert build_config(preset="paper", limits=Limits()).max_evaluations == 1_000_000
    with pytest.raises(ConfigError, match="over this farm's 2,000,000 per run"):
        build_config(
            preset="quick",
            overrides={"generations": 10**9, "max_evaluations": None},
            limits=Limits(),
        )


def test_limits_from_the_environment() -> None:
    assert Limits.from_env({}) == Limits()
    assert Limits.from_env({"ROBOFARM_MAX_POPULATION": "50"}).max_population == 50
    with pytest.raises(ValueError, match="ROBOFARM_MAX_DURATION: max_duration: must be a finite"):
        Limits.from_env({"ROBOFARM_MAX_DURATION": "inf"})
    with pytest.raises(ValueError, match="ROBOFARM_MAX_POPULATION='x': must be a number"):
        Limits.from_env({"ROBOFARM_MAX_POPULATION": "x"})
    with pytest.raises(ValueError, match="max_population"):
        Limits(max_population=0)


def test_two_budgets_given_together_are_refused() -> None:
    with pytest.raises(ConfigError, match="set one budget, not both") as caught:
        build_config(preset="quick", overrides={"generations": 2, "max_evaluations": 100})
    assert _issue_paths(caught.value) == [()]
    # One budget, the preset's other cleared by the caller: fine.
    assert build_config(preset="paper", overrides={"generations": 2, "max_evaluations": None})
