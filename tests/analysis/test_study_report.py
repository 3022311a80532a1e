"""Reports of studies: grouping by the factors (a run stopped early stays in its
condition), ``--by``, and the statistics (paired Wilcoxon, Holm) against known values."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from scipy import stats as scipy_stats

from robofarm import db
from robofarm.analysis import RunData, group_conditions, write_report
from robofarm.analysis.compare import compare_conditions, holm, wilcoxon_paired
from robofarm.coordinator.driving import serve_runs
from robofarm.experiments.design import parse_design
from robofarm.experiments.studies import create_study
from tests.analysis.conftest import make_run, sessions_for
from tests.conftest import TINY


def test_holm_by_hand() -> None:
    # sorted 0.01, 0.03, 0.04 -> x3, x2, x1 = 0.03, 0.06, 0.04 -> monotone 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == [1.0, 1.0]  # capped
    assert holm([]) == []


def test_wilcoxon_paired_against_hand_and_scipy() -> None:
    # 5 positive differences, no ties: W- = 0, exact two-sided p = 2 / 2**5
    assert wilcoxon_paired([1, 2, 3, 4, 5], [0, 0, 0, 0, 0]) == (0.0, pytest.approx(0.0625))
    x, y = [3.1, 2.0, 5.5, 4.2, 1.0, 2.2], [2.0, 2.5, 3.0, 1.1, 0.2, 2.9]
    expected = scipy_stats.wilcoxon(x, y, alternative="two-sided")
    assert wilcoxon_paired(x, y) == (expected.statistic, pytest.approx(expected.pvalue))
    assert wilcoxon_paired([1, 2], [1, 2]) == (0.0, 1.0)
    with pytest.raises(ValueError, match="y: must pair x"):
        wilcoxon_paired([1, 2], [1])


def _run(run_id: int, seed: int, budget: int, end: float, *, generations: int = 2) -> RunData:
    config = {"learning_budget": budget, "generations": generations}
    return dataclasses.replace(
        make_run(run_id, config, best_so_far=(0.0, end), evaluations=(10.0, 20.0)), seed=seed
    )


def test_seeds_pair_the_runs_and_holm_adjusts_the_family() -> None:
    runs = [_run(i, seed, 30, 1.0 + seed) for i, seed in enumerate((1, 2, 3, 4), 1)]
    runs += [_run(10 + i, seed, 1, 0.5 * seed) for i, seed in enumerate((1, 2, 3), 1)]
    runs += [_run(20 + i, seed, 5, 0.1 * seed) for i, seed in enumerate((7, 8), 1)]
    conditions = group_conditions(runs)
    found = compare_conditions(conditions, metric="best_so_far", axis="generation")
    assert len(found) == 3
    first = next(
        c for c in found if {c.first, c.second} == {"learning_budget=1", "learning_budget=30"}
    )
    assert first.pairs == 3  # seeds 1-3 in both
    ones, thirties = [0.5, 1.0, 1.5], [2.0, 3.0, 4.0]
    expected = scipy_stats.wilcoxon(ones, thirties)
    assert first.paired_p == pytest.approx(expected.pvalue)
    assert holm([c.p for c in found]) == pytest.approx([c.p_holm for c in found])
    unpaired = next(
        c
        for c in found
        if "learning_budget=5" in (c.first, c.second) and "learning_budget=1" in (c.first, c.second)
    )
    assert unpaired.pairs == 0 and math.isnan(unpaired.paired_p)


def test_a_run_stopped_early_stays_in_its_condition_and_by_chooses_keys() -> None:
    runs = [_run(1, 1, 30, 2.0), _run(2, 2, 30, 3.0, generations=1), _run(3, 1, 1, 1.0)]
    conditions = group_conditions(runs)
    assert [c.label for c in conditions] == ["learning_budget=1", "learning_budget=30"]
    assert conditions[1].run_ids == (1, 2)  # generations differ; a budget key is no condition
    by_budget = group_conditions(runs, by=["generations"])
    assert [c.label for c in by_budget] == ["generations=1", "generations=2"]
    with pytest.raises(ValueError, match="--by: colour: no run has"):
        group_conditions(runs, by=["colour"])
    with pytest.raises(ValueError, match="--by: seed"):
        group_conditions(runs, by=["seed"])


def test_a_studys_report_groups_by_its_factors(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'study.sqlite'}"
    sessions, engine = sessions_for(url)
    base = {k: v for k, v in TINY.items() if k != "learning_budget"}
    design = parse_design(
        {
            "name": "tiny",
            "preset": "quick",
            "seeds": [1, 2],
            "base": {**base, "mutation.sigma": 0.2},
            "factors": {"learning_budget": [2, 1]},
        }
    )
    try:
        study_id, run_ids = create_study(sessions, design)
        # one more run outside the study, which --study leaves out
        with sessions() as session:
            db.create_run(session, config=dict(base, seed=9), seed=9)
            session.commit()
        serve_runs(
            sessions, local=True, ray_address=None, poll_seconds=0.1, once=True, log=lambda _: None
        )
    finally:
        engine.dispose()
    report = write_report(url=url, out=tmp_path / "r", study_id=study_id, robots=False)
    assert (report.runs, report.conditions) == (4, 2)
    summary = (tmp_path / "r" / "summary.md").read_text()
    assert (
        "learning_budget=2" in summary
        and "mutation.sigma=" not in summary.split("## Comparisons")[1]
    )
    assert "Wilcoxon" in summary and "Holm" in summary
    assert "**Warning:** learning_budget=1 has 2 runs (fewer than 3)" in summary
    with pytest.raises(ValueError, match="--study: no study 5"):
        write_report(url=url, out=tmp_path / "s", study_id=5, robots=False)
    by = write_report(
        url=url, out=tmp_path / "t", study_id=study_id, by=["mutation.sigma"], robots=False
    )
    assert by.conditions == 1
    assert run_ids == sorted(run_ids)
