"""docs/reproduction.md's text: the claims' verdicts, the study that tested them beside the
paper's, the physics it ran under and the commands that regenerate it.

A pure function of the results (``analysis.reproduction``), the runs and their stacks: the
same database gives the same file, so the file in docs/ is checked against its database and
never edited by hand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

from robofarm.analysis.budget import BudgetStudy
from robofarm.analysis.claims import ClaimTest
from robofarm.analysis.load import RunData
from robofarm.analysis.posthoc import PosthocRun
from robofarm.analysis.reproduction import (
    ALPHA,
    BUDGET_SAMPLES,
    ClaimResult,
    TestResult,
    arm_of,
    verdict_counts,
)
from robofarm.worker.stack import UNKNOWN, describe

__all__ = ["FIGURE_FILES", "REGENERATE", "reproduction_markdown"]

FIGURE_FILES: Final = {
    "figure": "reproduction/figure.png",
    "posthoc": "reproduction/posthoc.png",
    "budget": "reproduction/budget.png",
}
"""Where the figures go, relative to the markdown file (``--out``)."""

REGENERATE: Final = "scripts/reproduce"
"""The one command that runs the study, its post-hoc phase and budget study, and writes
this file and its figures (its lines are printed in the file, read from the script)."""

_METRIC_WORDS: Final = {
    "best_so_far": "performance (best so far)",
    "diversity_paper": "diversity (paper's TED)",
    "posthoc_gain": "post-hoc gain",
    "posthoc_after": "after post-hoc",
    "best": "population best",
}
_PAPER_SCALE: Final = (
    ("population_size", "population", 200),
    ("offspring_size", "offspring a generation", 200),
    ("tournament_size", "tournament", 20),
    ("max_evaluations", "function evaluations a run", 1_000_000),
    ("duration", "trial (simulated s)", 30),
    ("physics", "physics preset", "paper"),
    ("terrain", "terrain", "rough"),
)


def _g(value: float, digits: int = 3) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}g}"


def _p(value: float) -> str:
    if not math.isfinite(value):
        return "n/a"
    return "< 0.0001" if value < 1e-4 else f"{value:.4f}"


def _mean_sd(values: Sequence[float]) -> str:
    if not values:
        return "n/a"
    array = np.asarray(values, dtype=np.float64)
    sd = float(array.std(ddof=1)) if array.size > 1 else math.nan
    return f"{_g(float(array.mean()))} ± {_g(sd)} (n = {array.size})"


def _where(result: TestResult) -> str:
    test = result.test
    if test.metric.startswith("posthoc"):
        return f"generation {_g(result.at, 6)}'s population"
    if test.axis == "generation":
        return f"generation {_g(result.at, 6)}"
    return f"{result.at:,.0f} evaluations"


def _expected(test: ClaimTest) -> str:
    return {
        "greater": "first higher",
        "less": "first lower",
        "none": "no difference",
        "greater-not-significant": "first higher, not significant",
    }[test.expect]


def _test_rows(results: Sequence[TestResult]) -> list[str]:
    lines = [
        "| comparison (first vs second) | read at | first: mean ± sd | second: mean ± sd | "
        "A12 | p | p (Holm) | paper | verdict |",
        "|---|---|---|---|---:|---:|---:|---|---|",
    ]
    for r in results:
        t = r.test
        second = _METRIC_WORDS[t.second_metric] if t.second_metric else None
        metric = _METRIC_WORDS[t.metric] + (f" vs {second}" if second else "")
        lines.append(
            f"| {metric}: {t.first.label} vs {t.second.label} ({_expected(t)}) | {_where(r)} | "
            f"{_mean_sd(r.first)} | {_mean_sd(r.second)} | {_g(r.a12, 2)} | {_p(r.p)} | "
            f"{_p(r.p_holm)} | {t.paper} | {r.verdict} |"
        )
    return lines


def _claim_section(result: ClaimResult) -> list[str]:
    claim = result.claim
    lines = [f"### Claim {claim.number}: {result.verdict}", "", f"> {claim.statement}", ""]
    if result.tests:
        lines += _test_rows(result.tests)
    elif result.budget is not None:
        budget = result.budget
        if budget.job_id is None:
            lines.append("No finished budget study in the database: not run.")
        else:
            lines += [
                f"Budget study job {budget.job_id}: the share of its own best a robot's "
                f"learning has found after {BUDGET_SAMPLES} samples, per group (95 % "
                "interval of the mean over robots).",
                "",
                "| group | robots | mean ± sd | 95 % interval | holds 0.5 |",
                "|---|---:|---|---|---|",
            ]
            for g in budget.groups:
                holds = "yes" if g.low <= 0.5 <= g.high else "no"
                lines.append(
                    f"| {g.group} | {g.robots} | {_g(g.mean)} ± {_g(g.std)} | "
                    f"{_g(g.low)} to {_g(g.high)} | {holds} |"
                )
    elif result.phase is not None:
        phase = result.phase
        total = len(phase.same) + len(phase.opposite)
        lines.append(
            f"The best robot of {len(phase.same)} of {total} runs has the same phase on its "
            f"mirrored joints; in {len(phase.opposite)} they are opposite"
            + (f" (runs {', '.join(str(r) for r in phase.opposite)})." if phase.opposite else ".")
        )
    return [*lines, ""]


def _scale(runs: Sequence[RunData], posthoc: Mapping[int, PosthocRun]) -> list[str]:
    def shared(key: str) -> str:
        values = {run.config.get(key) for run in runs}
        return ", ".join(
            f"{v:,}" if isinstance(v, int) else str(v) for v in sorted(values, key=str)
        )

    lines = ["| | the paper | this study |", "|---|---:|---:|"]
    for key, words, paper in _PAPER_SCALE:
        shown = f"{paper:,}" if isinstance(paper, int) else str(paper)
        lines.append(f"| {words} | {shown} | {shared(key)} |")
    for learning, words, paper in ((True, "with learning", 166), (False, "evolution only", 5000)):
        ends = sorted({run.last_generation for run in runs if arm_of(run).learning is learning})
        lines.append(
            f"| last generation, {words} | {paper:,} | {', '.join(str(e) for e in ends) or 'n/a'} |"
        )
    per_condition = sorted({str(n) for n in _arm_counts(runs).values()})
    lines.append(f"| runs per condition | 12 | {', '.join(per_condition)} |")
    samples = sorted({found.samples for found in posthoc.values()})
    lines.append(
        f"| post-hoc samples a robot | 500 | {', '.join(str(s) for s in samples) or 'not run'} |"
    )
    return lines


def _physics(runs: Sequence[RunData], stacks: Mapping[int, Mapping[str, Any] | None]) -> list[str]:
    groups: dict[str, list[int]] = {}
    for run in sorted(runs, key=lambda r: r.id):
        stack = stacks.get(run.id)
        fingerprint = (
            str(stack.get("fingerprint")) if stack and stack.get("fingerprint") else UNKNOWN
        )
        groups.setdefault(fingerprint, []).append(run.id)
    lines = ["| physics fingerprint | stack | runs |", "|---|---|---:|"]
    for fingerprint, ids in groups.items():
        text = "not recorded" if fingerprint == UNKNOWN else describe(stacks.get(ids[0]))
        lines.append(f"| `{fingerprint}` | {text} | {len(ids)} |")
    return lines


def _arm_counts(runs: Sequence[RunData]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for run in runs:
        counts[arm_of(run).label] = counts.get(arm_of(run).label, 0) + 1
    return counts


def _per_condition(runs: Sequence[RunData]) -> int:
    return min(_arm_counts(runs).values())


def _floor(runs: Sequence[RunData], tested: int) -> float:
    """The smallest Holm-adjusted p the family can reach: the exact two-sided
    Mann-Whitney p of two fully separated conditions, times the comparisons."""
    n = _per_condition(runs)
    return min(1.0, 2 / math.comb(2 * n, n) * max(tested, 1))


def reproduction_markdown(
    results: Sequence[ClaimResult],
    *,
    runs: Sequence[RunData],
    study: str,
    source: str,
    posthoc: Mapping[int, PosthocRun],
    budget: BudgetStudy | None,
    stacks: Mapping[int, Mapping[str, Any] | None],
    commands: Sequence[str],
    table1: str,
) -> str:
    """The whole file."""
    tally = ", ".join(f"{n} {verdict}" for verdict, n in verdict_counts(results).items())
    tested = sum(1 for r in results for t in r.tests if math.isfinite(t.p))
    lines = [
        "# The paper's findings, reproduced at a reduced scale",
        "",
        f"Generated by `robofarm report --reproduction` from the database of study {study} "
        f"({source}); do not edit by hand: `{REGENERATE}` runs the study again and writes "
        "this file and its figures. Each claim of the paper's Results and Discussion is "
        "tested as the paper tested it, with a two-sided Mann-Whitney U over the runs of two "
        "conditions, the Vargha-Delaney A12 (the chance that a run of the first ends higher "
        "than one of the second) and Holm's correction over every comparison below.",
        "",
        f"**Verdicts: {tally}** (of {len(results)} claims).",
        "",
        "| claim | verdict |",
        "|---|---|",
        *(f"| {r.claim.number}. {r.claim.statement} | {r.verdict} |" for r in results),
        "",
        "## What ran",
        "",
        "The paper's 2 x 2 design (elitist or generational survivor selection, with or "
        "without learning of 30 samples) under its budget rule: every run spends the same "
        "function evaluations, so a run without learning evolves 30 times as many "
        "generations. Scaled down as below; the seeds are the same in every condition.",
        "",
        *_scale(runs, posthoc),
        "",
        f"{_per_condition(runs)} runs a condition, with the same seeds in each: 8 is the "
        "fewest at which the exact two-sided Mann-Whitney p of two conditions can fall "
        "below the paper's 0.001 even with one run out of order (7 and 7 need a perfect "
        "separation). Trials under `fast` physics where the paper used its own model: what "
        "that costs (how `fast` ranks robots against `paper`, and a `fast` run's best "
        "robots re-evaluated under `paper`) is measured in [fidelity.md](fidelity.md) and "
        "[benchmarks.md](benchmarks.md).",
        "",
        *_physics(runs, stacks),
        "",
        "## How a verdict is decided",
        "",
        f"Where the paper found a difference: **reproduced** when this study finds it in the "
        f"same direction with a Holm-adjusted p below {ALPHA}, **not reproduced** when it "
        f"finds the opposite one below {ALPHA}, **inconclusive** otherwise (at this scale, too "
        "few or too short runs to tell). Where the paper found none: reproduced when the "
        f"unadjusted p is at least {ALPHA}, not reproduced below it. The paper's own "
        f"thresholds (p < 0.001) are shown beside: with {_per_condition(runs)} runs a "
        f"condition and {tested} comparisons in the family, a Holm-adjusted p cannot go "
        f"below {_p(_floor(runs, tested))}, so they are not the bar here. Over "
        "generations, values are read at the last generation every run with learning "
        "reaches (the paper's 166th); over function evaluations at "
        "the last count every run of both conditions reaches. Performance is the best "
        "fitness so far (m), diversity the mean pairwise tree edit distance of the paper's "
        "code.",
        "",
        "## Claim by claim",
        "",
    ]
    for result in results:
        lines += _claim_section(result)
    lines += [
        "## Figures",
        "",
        "The paper's four panels (mean over runs, ± one standard deviation):",
        "",
        f"![performance and diversity over generations and function evaluations]"
        f"({FIGURE_FILES['figure']})",
        "",
    ]
    if table1:
        lines += [
            table1.rstrip("\n").replace("## ", "### ", 1),
            "",
            "![the population's best before and after the post-hoc phase]"
            f"({FIGURE_FILES['posthoc']})",
            "",
        ]
    if budget is not None:
        lines += [
            f"![the learning-budget curve]({FIGURE_FILES['budget']})",
            "",
        ]
    lines += [
        "## Regenerate",
        "",
        f"`{REGENERATE}` runs, in a fresh database:",
        "",
        "```sh",
        *(f"STUDY=$({c})" if i == 0 else c for i, c in enumerate(commands)),
        "```",
        "",
    ]
    return "\n".join(lines)


REPRODUCE_COMMANDS: Final = (
    "robofarm study create --preset paper-reduced --yes",
    "robofarm study resume $STUDY",
    "robofarm posthoc --study $STUDY --generation 6 --samples 100 --yes",
    "robofarm budget-study --random 16 --preset fast --duration 5 --terrain rough --yes",
    "robofarm report --study $STUDY --reproduction --out docs --force",
)
"""What ``scripts/reproduce`` runs, in order, with the database of ``$ROBOFARM_DATABASE_URL``
and ``$STUDY`` the id the first prints (a test keeps the script's lines equal to these):
the study; the paper's post-hoc phase on the population of the last generation the
learning runs reach (6 here, the paper's 166th), 100 samples for the paper's 500; a
budget study of 16 random robots for the paper's 100 random and evolved ones."""
