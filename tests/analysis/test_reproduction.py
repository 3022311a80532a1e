"""The paper's claims tested on runs: the verdict rules, the whole family's Holm
correction, and docs/reproduction.md written from a real tiny study's database (its numbers
are the database's, not typed in), with ``scripts/reproduce`` running what the file says."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm.analysis import load_dataset
from robofarm.analysis.claims import CLAIMS
from robofarm.analysis.compare import holm, mann_whitney
from robofarm.analysis.reproduction import claim_verdict, reproduce, test_verdict
from robofarm.analysis.reproduction_text import REPRODUCE_COMMANDS
from robofarm.analysis.stats import value_at_evaluations
from robofarm.cli import main
from tests.analysis.conftest import make_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("expect", "p", "p_holm", "effect", "verdict"),
    [
        ("greater", 0.001, 0.01, 0.9, "reproduced"),
        ("greater", 0.001, 0.01, 0.1, "not reproduced"),
        ("greater", 0.001, 0.2, 0.9, "inconclusive"),
        ("less", 0.001, 0.01, 0.1, "reproduced"),
        ("none", 0.3, 1.0, 0.6, "reproduced"),
        ("none", 0.01, 0.2, 0.8, "not reproduced"),  # unadjusted: no agreement made by Holm
        ("greater-not-significant", 0.3, 1.0, 0.7, "reproduced"),
        ("greater-not-significant", 0.3, 1.0, 0.4, "inconclusive"),
        ("greater-not-significant", 0.01, 0.1, 0.9, "not reproduced"),
        ("greater", math.nan, math.nan, math.nan, "not run"),
    ],
)
def test_verdict_rules(expect: str, p: float, p_holm: float, effect: float, verdict: str) -> None:
    assert test_verdict(expect, p, p_holm, effect) == verdict


@given(st.lists(st.sampled_from(["reproduced", "not reproduced", "inconclusive"]), min_size=1))
def test_one_failed_comparison_fails_its_claim(verdicts: list[str]) -> None:
    result = claim_verdict(verdicts)  # type: ignore[arg-type]
    if "not reproduced" in verdicts:
        assert result == "not reproduced"
    elif set(verdicts) == {"reproduced"}:
        assert result == "reproduced"
    else:
        assert result == "inconclusive"


def _design_runs() -> list:  # type: ignore[type-arg]
    """Four arms of 8 runs (few enough runs and the Holm family is never significant):
    learning ends at generation 2 (60 evaluations a generation, 180 in all), evolution only
    at 60 (2 a generation, 122 in all); generational runs are the
    more diverse, learning runs the fitter, and diversity does not change with learning."""
    runs = []
    run_id = 0
    for selection in ("elitist", "generational"):
        for budget in (30, 1):
            for seed in range(8):
                run_id += 1
                generations = 3 if budget == 30 else 61
                per = 60 if budget == 30 else 2
                diversity = (20.0 if selection == "generational" else 5.0) + seed
                fitness = [(2.0 if budget == 30 else 1.0) + 0.01 * seed] * generations
                runs.append(
                    make_run(
                        run_id,
                        {"survivor_selection": selection, "learning_budget": budget},
                        best_so_far=fitness,
                        evaluations=[per * (g + 1) for g in range(generations)],
                        diversity_paper=[diversity] * generations,
                    )
                )
    return runs


def test_claims_on_runs_of_known_shape() -> None:
    runs = _design_runs()
    results = {r.claim.number: r for r in reproduce(runs, posthoc={}, budget=None, phases={})}
    # 1: generational more diverse than elitist at the common end, with and without learning
    first = results[1].tests[0]
    assert first.first == tuple(20.0 + s for s in range(8))
    assert first.second == tuple(5.0 + s for s in range(8))
    assert first.a12 == 1.0 and first.p == mann_whitney(first.first, first.second)[1]
    # 4: over generations, read at the learning runs' last generation (2)
    assert {t.at for t in results[4].tests} == {2.0}
    assert results[4].tests[0].first == tuple(2.0 + 0.01 * s for s in range(8))
    # over evaluations: at the last count every run of both arms reaches (122)
    assert results[2].tests[1].at == 122.0
    assert results[2].tests[1].first[0] == value_at_evaluations(runs[0], "best_so_far", 122.0)
    # the whole family is one Holm correction
    tested = [t for r in results.values() for t in r.tests if math.isfinite(t.p)]
    assert [t.p_holm for t in tested] == pytest.approx(holm([t.p for t in tested]))
    # no post-hoc job, budget study or phases: those claims are not run
    assert results[7].verdict == "not run"
    assert results[8].verdict == "not run" and results[9].verdict == "not run"
    assert results[1].verdict == "reproduced"
    assert results[6].tests[2].verdict == "inconclusive"  # equal diversity: no difference


def test_phase_claim_counts_runs(tmp_path: Path) -> None:
    runs = _design_runs()
    phases = {run.id: "same" for run in runs}
    results = reproduce(runs, posthoc={}, budget=None, phases=phases)
    assert results[8].verdict == "reproduced"
    phases[3] = "opposite"
    phase = reproduce(runs, posthoc={}, budget=None, phases=phases)[8].phase
    assert phase is not None and phase.opposite == (3,) and phase.verdict == "not reproduced"


def test_every_claim_is_in_the_papers_order() -> None:
    assert [claim.number for claim in CLAIMS] == list(range(1, 10))


def test_reproduction_is_written_from_the_studys_database(
    frames_sqlite_url: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "docs"
    assert main(["report", "--study", "1", "--reproduction", "--out", str(out), "--db",
                 frames_sqlite_url]) == 0  # fmt: skip
    said = capsys.readouterr().out
    assert "the paper's 9 claims" in said
    text = (out / "reproduction.md").read_text(encoding="utf-8")
    assert (out / "reproduction" / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # claim 1's first row: generational against elitist evolution only, from the database
    runs = load_dataset(frames_sqlite_url, study_id=1).runs
    generational = [
        r
        for r in runs
        if r.config["survivor_selection"] == "generational" and r.config["learning_budget"] == 1
    ]
    elitist = [
        r
        for r in runs
        if r.config["survivor_selection"] == "elitist" and r.config["learning_budget"] == 1
    ]
    at = min(float(r.evaluations[-1]) for r in [*generational, *elitist])
    values = [value_at_evaluations(r, "diversity_paper", at) for r in generational]
    mean = sum(values) / len(values)
    row = next(
        line
        for line in text.splitlines()
        if "generational, evolution only vs elitist, evolution only (first higher)" in line
    )
    assert f"{at:,.0f} evaluations" in row
    assert f"{mean:.3g} ±" in row
    assert "Generated by `robofarm report --reproduction`" in text
    for command in REPRODUCE_COMMANDS:
        assert command in text
    # a second run without --force keeps the file; with it, the same bytes
    assert main(["report", "--study", "1", "--reproduction", "--out", str(out), "--db",
                 frames_sqlite_url]) == 2  # fmt: skip
    assert "--out" in capsys.readouterr().err
    before = (out / "reproduction.md").read_bytes()
    assert main(["report", "--study", "1", "--reproduction", "--out", str(out), "--force",
                 "--db", frames_sqlite_url]) == 0  # fmt: skip
    assert (out / "reproduction.md").read_bytes() == before


def test_reproduction_needs_a_study(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", "--reproduction", "--db", "sqlite://"]) == 2
    assert "--study" in capsys.readouterr().err


def test_the_script_runs_the_commands_the_file_prints() -> None:
    script = (ROOT / "scripts" / "reproduce").read_text(encoding="utf-8")
    lines = [line for line in script.splitlines() if line.startswith("robofarm ")]
    created = re.search(r"STUDY=\$\((robofarm [^)]*)\)", script)
    assert created is not None
    assert [created.group(1), *lines] == list(REPRODUCE_COMMANDS)
