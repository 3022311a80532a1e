"""Whether a study shows what the paper showed: the claims of ``analysis.claims`` tested
on its runs, each with a verdict in words (``robofarm report --reproduction``).

Every comparison is the paper's test, a two-sided Mann-Whitney U over the runs of two
arms, with the Vargha-Delaney A12 beside it and Holm's correction over every comparison of
every claim (one family: the question is the whole paper's). The verdict of a comparison:

* the paper found a difference: **reproduced** when this study finds it in the same
  direction with a Holm-adjusted p below 0.05; **not reproduced** when it finds the
  opposite one below 0.05; otherwise **inconclusive at this scale** (too few runs, or too
  short ones, to tell);
* the paper found none (its p > 0.05): **reproduced** when the unadjusted p is at least
  0.05 (unadjusted, so that the correction cannot manufacture an agreement), else **not
  reproduced**; where the paper also names a direction (claim 3), a difference the other
  way that is not significant is **inconclusive**.

A claim is reproduced when all of its comparisons are, not reproduced when any is not, and
inconclusive otherwise. The budget claim is reproduced when the 95 % interval of the mean
share of its best a robot reaches after 30 samples holds 0.5; the phase claim when the best
robot of every run has the same phase on its mirrored joints. Nothing here is written by
hand: the same database gives the same text.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Final, Literal

from scipy import stats as scipy_stats

from robofarm.analysis.budget import BudgetStudy
from robofarm.analysis.claims import CLAIMS, Arm, Claim, ClaimTest
from robofarm.analysis.compare import a12, common_end, holm, mann_whitney
from robofarm.analysis.load import RunData
from robofarm.analysis.posthoc import PosthocRun
from robofarm.analysis.stats import value_at_evaluations, value_at_generation

__all__ = [
    "ALPHA",
    "BUDGET_SAMPLES",
    "BudgetResult",
    "ClaimResult",
    "PhaseResult",
    "TestResult",
    "Verdict",
    "arm_of",
    "claim_verdict",
    "reproduce",
    "test_verdict",
    "verdict_counts",
]

Verdict = Literal["reproduced", "not reproduced", "inconclusive", "not run"]
ALPHA: Final = 0.05
BUDGET_SAMPLES: Final = 30
"""The sample count at which the paper reads its budget figure (its learning budget)."""


def arm_of(run: RunData) -> Arm:
    """The run's arm: its survivor selection, and learning when its budget is above 1."""
    selection = run.config.get("survivor_selection", "elitist")
    if selection not in ("elitist", "generational"):
        raise ValueError(f"run {run.id}: survivor_selection {selection!r} is not in the design")
    return Arm(selection=selection, learning=int(run.config.get("learning_budget", 30)) > 1)


@dataclass(frozen=True, slots=True, kw_only=True)
class TestResult:
    test: ClaimTest
    at: float
    """The generation or evaluation count the values are read at (NaN: nothing to read)."""
    first: tuple[float, ...]
    second: tuple[float, ...]
    p: float = math.nan
    p_holm: float = math.nan
    a12: float = math.nan
    verdict: Verdict = "not run"

    __test__ = False  # a result, not a pytest class


def test_verdict(expect: str, p: float, p_holm: float, effect: float) -> Verdict:
    """The rule of the module's docstring for one comparison."""
    if not math.isfinite(p):
        return "not run"
    if expect in ("greater", "less"):
        right = effect > 0.5 if expect == "greater" else effect < 0.5
        if p_holm < ALPHA:
            return "reproduced" if right else "not reproduced"
        return "inconclusive"
    if p < ALPHA:
        return "not reproduced"
    if expect == "greater-not-significant" and effect <= 0.5:
        return "inconclusive"
    return "reproduced"


test_verdict.__test__ = False  # type: ignore[attr-defined]  # a rule, not a pytest test


def claim_verdict(verdicts: Sequence[Verdict]) -> Verdict:
    if not verdicts or all(v == "not run" for v in verdicts):
        return "not run"
    if any(v == "not reproduced" for v in verdicts):
        return "not reproduced"
    if all(v == "reproduced" for v in verdicts):
        return "reproduced"
    return "inconclusive"


def _learning_end(runs: Sequence[RunData]) -> float:
    """The last generation every learning run reaches: the paper's 166th."""
    learning = [run for run in runs if arm_of(run).learning]
    return common_end(learning or list(runs), "best_so_far", "generation")


def _read(
    runs: Sequence[RunData],
    metric: str,
    test: ClaimTest,
    at: float,
    posthoc: Mapping[int, PosthocRun],
) -> tuple[float, ...]:
    values: list[float] = []
    for run in runs:
        if metric in ("posthoc_gain", "posthoc_after"):
            found = posthoc.get(run.id)
            if found is None:
                continue
            value = found.after - found.before if metric == "posthoc_gain" else found.after
        elif test.axis == "generation":
            value = value_at_generation(run, metric, int(at))
        else:
            value = value_at_evaluations(run, metric, at)
        if math.isfinite(value):
            values.append(value)
    return tuple(values)


def _posthoc_generation(posthoc: Mapping[int, PosthocRun], fallback: float) -> float:
    generations = {found.generation for found in posthoc.values()}
    return float(min(generations)) if generations else fallback


def _measure(
    test: ClaimTest,
    by_arm: Mapping[Arm, Sequence[RunData]],
    learning_end: float,
    posthoc: Mapping[int, PosthocRun],
) -> TestResult:
    first_runs, second_runs = by_arm.get(test.first, ()), by_arm.get(test.second, ())
    if not first_runs or not second_runs:
        return TestResult(test=test, at=math.nan, first=(), second=())
    if test.metric.startswith("posthoc"):
        at = _posthoc_generation(posthoc, learning_end)
    elif test.axis == "generation":
        at = learning_end
    else:
        at = common_end([*first_runs, *second_runs], test.metric, "evaluations")
    if not math.isfinite(at):
        return TestResult(test=test, at=at, first=(), second=())
    first = _read(first_runs, test.metric, test, at, posthoc)
    second = _read(second_runs, test.second_metric or test.metric, test, at, posthoc)
    if not first or not second:
        return TestResult(test=test, at=at, first=first, second=second)
    _, p = mann_whitney(first, second)
    return TestResult(test=test, at=at, first=first, second=second, p=p, a12=a12(first, second))


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetGroupResult:
    group: str
    robots: int
    mean: float
    std: float
    low: float
    high: float


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetResult:
    job_id: int | None
    groups: tuple[BudgetGroupResult, ...]
    verdict: Verdict


def _budget(study: BudgetStudy | None) -> BudgetResult:
    if study is None:
        return BudgetResult(job_id=None, groups=(), verdict="not run")
    groups = []
    index = min(BUDGET_SAMPLES, study.max_samples) - 1
    for g in study.groups:
        n = g.tasks - g.excluded
        if n == 0:
            continue
        mean, std = float(g.mean[index]), float(g.std[index])
        half = float(scipy_stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n) if n > 1 else math.nan
        groups.append(
            BudgetGroupResult(
                group=g.group, robots=n, mean=mean, std=std, low=mean - half, high=mean + half
            )
        )
    verdicts: list[Verdict] = [
        "reproduced" if g.low <= 0.5 <= g.high else "not reproduced" for g in groups
    ]
    return BudgetResult(job_id=study.job_id, groups=tuple(groups), verdict=claim_verdict(verdicts))


@dataclass(frozen=True, slots=True, kw_only=True)
class PhaseResult:
    same: tuple[int, ...]
    """Runs whose best robot has the same phase on its mirrored joints."""
    opposite: tuple[int, ...]
    verdict: Verdict


def _phase(phases: Mapping[int, str]) -> PhaseResult:
    same = tuple(sorted(r for r, phase in phases.items() if phase == "same"))
    other = tuple(sorted(r for r, phase in phases.items() if phase != "same"))
    verdict: Verdict = "not run" if not phases else "not reproduced" if other else "reproduced"
    return PhaseResult(same=same, opposite=other, verdict=verdict)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClaimResult:
    claim: Claim
    tests: tuple[TestResult, ...] = ()
    budget: BudgetResult | None = None
    phase: PhaseResult | None = None

    @property
    def verdict(self) -> Verdict:
        if self.budget is not None:
            return self.budget.verdict
        if self.phase is not None:
            return self.phase.verdict
        return claim_verdict([t.verdict for t in self.tests])


def reproduce(
    runs: Sequence[RunData],
    *,
    posthoc: Mapping[int, PosthocRun],
    budget: BudgetStudy | None,
    phases: Mapping[int, str],
) -> tuple[ClaimResult, ...]:
    """Every claim of ``analysis.claims`` tested on ``runs`` (a study of the 2 x 2 design),
    their post-hoc phases, the budget study and each run's best robot's mirror phase."""
    if not runs:
        raise ValueError("runs: need the runs of a study")
    by_arm: dict[Arm, list[RunData]] = {}
    for run in sorted(runs, key=lambda r: r.id):
        by_arm.setdefault(arm_of(run), []).append(run)
    end = _learning_end(runs)
    measured = {
        (claim.number, index): _measure(test, by_arm, end, posthoc)
        for claim in CLAIMS
        for index, test in enumerate(claim.comparisons)
    }
    tested = [key for key, result in measured.items() if math.isfinite(result.p)]
    adjusted = dict(zip(tested, holm([measured[key].p for key in tested]), strict=True))
    results = []
    for claim in CLAIMS:
        if claim.kind == "budget":
            results.append(ClaimResult(claim=claim, budget=_budget(budget)))
            continue
        if claim.kind == "phase":
            results.append(ClaimResult(claim=claim, phase=_phase(phases)))
            continue
        tests = []
        for index, test in enumerate(claim.comparisons):
            result = measured[(claim.number, index)]
            if (claim.number, index) in adjusted:
                p_holm = adjusted[(claim.number, index)]
                verdict = test_verdict(test.expect, result.p, p_holm, result.a12)
                result = replace(result, p_holm=p_holm, verdict=verdict)
            tests.append(result)
        results.append(ClaimResult(claim=claim, tests=tuple(tests)))
    return tuple(results)


def verdict_counts(results: Sequence[ClaimResult]) -> dict[str, int]:
    """How many claims got each verdict, verdicts in alphabetical order."""
    counts: dict[str, int] = {}
    for result in results:
        counts[result.verdict] = counts.get(result.verdict, 0) + 1
    return dict(sorted(counts.items()))
