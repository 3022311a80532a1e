"""``summary.md``: what a researcher reads first, in the paper's terms.

It states what was compared and how before any number (which runs, what the conditions
differ in, where "the end" is, that p-values are uncorrected), so the file stands on its
own in a lab notebook or a pull request, with the figures embedded beside it.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

from robofarm.analysis.compare import AXES, Axis, Comparison, compare_conditions
from robofarm.analysis.conditions import Condition, format_value, shared_config
from robofarm.analysis.figures import FIGURES
from robofarm.analysis.load import Dataset, RunData, format_run_ids
from robofarm.analysis.stats import Estimate, mean_ci
from robofarm.worker.stack import UNKNOWN, describe

__all__ = ["METRIC_NAMES", "Stacks", "summary_markdown"]

METRIC_NAMES: Final = {
    "best_so_far": "best fitness so far",
    "best": "best fitness of the population",
    "mean": "mean fitness of the population",
    "diversity": "diversity (tree edit distance, zss)",
    "diversity_paper": "diversity (the paper's top-down TED)",
}
_COMPARED: Final = ("best_so_far", "diversity", "diversity_paper")


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _g(value: float, digits: int = 4) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}g}"


def _estimate(estimate: Estimate | None) -> str:
    if estimate is None:
        return "n/a"
    if estimate.n == 1:
        return f"{_g(estimate.mean)} (1 run)"
    return f"{_g(estimate.mean)} ± {_g(estimate.half_width, 2)}"


def _final(runs: Sequence[RunData], metric: str) -> Estimate | None:
    """The mean over runs of each run's last recorded value."""
    values = []
    for run in runs:
        finite = run.metric(metric)[np.isfinite(run.metric(metric))]
        if finite.size:
            values.append(float(finite[-1]))
    return mean_ci(values) if values else None


def _span(values: Sequence[int]) -> str:
    low, high = min(values), max(values)
    return f"{low:,}" if low == high else f"{low:,}–{high:,}"


def _statuses(runs: Sequence[RunData]) -> str:
    counts = Counter(run.status for run in runs)
    return ", ".join(f"{counts[s]} {s}" for s in sorted(counts))


def _ids(ids: Sequence[int]) -> str:
    return format_run_ids(ids).replace(",", ", ")


def _at(axis: Axis, at: float) -> str:
    return f"generation {int(at):,}" if axis == "generation" else f"{round(at):,} evaluations"


def _header(dataset: Dataset, conditions: Sequence[Condition]) -> list[str]:
    runs = dataset.runs
    keys = conditions[0].keys
    lines = ["# robofarm report", ""]
    lines.append(
        f"{len(runs)} runs ({_ids([r.id for r in runs])}) from `{dataset.source}`, "
        f"in {len(conditions)} condition{'s' if len(conditions) != 1 else ''}."
    )
    if keys:
        lines.append(
            "The conditions are the config keys that differ between the runs, seed aside: "
            + ", ".join(f"`{k}`" for k in keys)
            + "."
        )
    else:
        lines.append("The runs differ only in their seeds: one condition.")
    shared = shared_config(runs)
    if shared:
        lines.append(
            "Every run shares "
            + ", ".join(f"`{k}={format_value(v)}`" for k, v in shared.items())
            + "."
        )
    lines.append("")
    in_progress = [r for r in runs if r.in_progress]
    if in_progress:
        lines.append(
            f"**Still in progress:** {_ids([r.id for r in in_progress])} "
            f"({_statuses(in_progress)}), included with the generations completed so far: "
            "comparisons stop where every compared run has got to, and the later points of "
            "the curves average fewer runs. Run the report again once every run has ended."
        )
        lines.append("")
    ended = [r for r in runs if r.status in ("failed", "cancelled")]
    if ended:
        lines.append(
            f"**Ended early:** {_ids([r.id for r in ended])} ({_statuses(ended)}), "
            "included with the generations they completed."
        )
        lines.append("")
    if dataset.without_generations:
        one = len(dataset.without_generations) == 1
        lines.append(
            f"{'Run' if one else 'Runs'} {_ids(list(dataset.without_generations))} "
            f"{'has' if one else 'have'} no completed generation yet and "
            f"{'is' if one else 'are'} left out."
        )
        lines.append("")
    return lines


Stacks = Mapping[int, Mapping[str, Any] | None]
"""Each run's recorded stack (``worker.stack.Stack.as_dict``) by run id; None: unknown."""


def _fingerprint_of(stacks: Stacks, run_id: int) -> str:
    stack = stacks.get(run_id)
    fingerprint = stack.get("fingerprint") if stack else None
    return str(fingerprint) if fingerprint else UNKNOWN


def _shown_fingerprint(fingerprint: str) -> str:
    return fingerprint if fingerprint == UNKNOWN else f"`{fingerprint}`"


def _by_fingerprint(stacks: Stacks, run_ids: Sequence[int]) -> dict[str, list[int]]:
    """The run ids under each fingerprint, in order of their first run."""
    groups: dict[str, list[int]] = {}
    for run_id in sorted(run_ids):
        groups.setdefault(_fingerprint_of(stacks, run_id), []).append(run_id)
    return groups


def _runs_under(groups: Mapping[str, Sequence[int]]) -> str:
    return "; ".join(
        f"{'run' if len(ids) == 1 else 'runs'} {_ids(ids)} "
        + ("with no recorded stack (unknown)" if f == UNKNOWN else f"under `{f}`")
        for f, ids in groups.items()
    )


def _physics(conditions: Sequence[Condition], stacks: Stacks) -> list[str]:
    """Which physics stacks simulated the runs, how many runs each, and a warning for each
    condition whose runs were not all simulated by one (or conditions that differ in it)."""
    run_ids = [run_id for c in conditions for run_id in c.run_ids]
    groups = _by_fingerprint(stacks, run_ids)
    lines = [
        "## Physics",
        "",
        "The software that simulated the runs, recorded by each run when it was created "
        "(`robofarm runs` lists every run's): a trial's numbers, and the gaits that grow out "
        "of them, are reproducible only under the same physics fingerprint (robofarm's "
        "release, Python's minor version, the physics packages' versions, the platform); "
        "unknown is a run recorded before runs stored their stack.",
        "",
        "| physics | stack | runs |",
        "| --- | --- | --- |",
    ]
    for fingerprint, ids in groups.items():
        line = "not recorded" if fingerprint == UNKNOWN else describe(stacks.get(ids[0]))
        lines.append(
            f"| {_shown_fingerprint(fingerprint)} | {_cell(line)} | {len(ids)} ({_ids(ids)}) |"
        )
    lines.append("")
    mixed = False
    for c in conditions:
        within = _by_fingerprint(stacks, c.run_ids)
        if len(within) > 1:
            mixed = True
            lines += [
                f"**Mixed physics:** the runs of {_cell(c.label)} were not all simulated by "
                f"the same physics ({_runs_under(within)}): its mean and spread may mix runs "
                "whose numbers differ for that reason alone.",
                "",
            ]
    if not mixed and len(groups) > 1:
        each = "; ".join(
            f"{_cell(c.label)} under {_shown_fingerprint(_fingerprint_of(stacks, c.run_ids[0]))}"
            for c in conditions
        )
        lines += [
            "**Physics differs between conditions:** each condition's runs share one "
            f"physics, but not every condition the same ({each}): a difference between "
            "them may be the physics's, not the conditions'.",
            "",
        ]
    return lines


def _conditions_table(conditions: Sequence[Condition]) -> list[str]:
    lines = [
        "## Conditions",
        "",
        "At the end = each run's last completed generation; ± is the half-width of the "
        "95 % Student-t confidence interval of the mean over runs. Diversity is the mean "
        "pairwise tree edit distance of the population's genome trees, twice: zss "
        "(Zhang-Shasha, unit costs) and the paper's top-down distance (whole subtrees "
        "inserted or deleted), the measure of the paper's figures.",
        "",
        "| condition | runs | status | last generation | evaluations "
        "| best fitness so far at the end (m) | diversity at the end: zss "
        "| diversity at the end: paper's TED |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in conditions:
        runs = c.runs
        lines.append(
            f"| {_cell(c.label)} | {len(runs)} ({_ids(list(c.run_ids))}) | {_statuses(runs)} "
            f"| {_span([r.last_generation for r in runs])} "
            f"| {_span([int(r.evaluations[-1]) for r in runs])} "
            f"| {_estimate(_final(runs, 'best_so_far'))} "
            f"| {_estimate(_final(runs, 'diversity'))} "
            f"| {_estimate(_final(runs, 'diversity_paper'))} |"
        )
    lines.append("")
    return lines


def _p(value: float) -> str:
    return "–" if not math.isfinite(value) else _g(value, 3)


def _comparison_rows(comparisons: Sequence[Comparison]) -> list[str]:
    lines = [
        "| first | second | at | runs | mean first | mean second | U | p | p (Holm) | A12 "
        "| effect | pairs | Wilcoxon p | Wilcoxon p (Holm) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in comparisons:
        lines.append(
            f"| {_cell(c.first)} | {_cell(c.second)} | {_at(c.axis, c.at)} "
            f"| {len(c.first_values)} vs {len(c.second_values)} "
            f"| {_g(mean_ci(c.first_values).mean)} | {_g(mean_ci(c.second_values).mean)} "
            f"| {_g(c.u)} | {_g(c.p, 3)} | {_p(c.p_holm)} | {c.a12:.3f} | {c.magnitude} "
            f"| {c.pairs} | {_p(c.paired_p)} | {_p(c.paired_p_holm)} |"
        )
    return lines


MIN_RUNS: Final = 3
"""Fewer runs than this in a condition: its tests can hardly reach significance."""


def _few_runs(conditions: Sequence[Condition]) -> list[str]:
    few = [c for c in conditions if len(c.runs) < MIN_RUNS]
    return [
        f"**Warning:** {_cell(c.label)} has {len(c.runs)} run{'s' if len(c.runs) != 1 else ''}"
        f" (fewer than {MIN_RUNS}): its tests have almost no power."
        for c in few
    ] + ([""] if few else [])


def _comparisons(conditions: Sequence[Condition]) -> list[str]:
    lines = ["## Comparisons", ""]
    if len(conditions) < 2:
        lines += ["One condition only: nothing to compare.", ""]
        return lines
    lines += [
        "Two-sided Mann-Whitney U tests between every pair of conditions, as in the paper, "
        "each at the last generation (or the largest evaluation count) that every run of "
        "both conditions reached. U is scipy's statistic for the first condition. A12 "
        "(Vargha-Delaney) is the probability that a run of the first condition ends higher "
        "than a run of the second: 0.5 is no difference; the effect is negligible below "
        "0.56 (above 0.44), small from 0.56, medium from 0.64, large from 0.71. Runs of "
        "equal seeds start from the same initial robots, so where seeds pair the runs a "
        "two-sided Wilcoxon signed-rank test over the pairs is given too. Holm's correction "
        "adjusts the p-values over the comparisons of each table.",
        "",
        *_few_runs(conditions),
    ]
    for metric in _COMPARED:
        for axis in AXES:
            where = (
                "the last generation both reach"
                if axis == "generation"
                else "the largest evaluation count both reach"
            )
            name = METRIC_NAMES[metric]
            lines += [f"### {name[:1].upper()}{name[1:]} at {where}", ""]
            found = compare_conditions(conditions, metric=metric, axis=axis)
            if found:
                lines += _comparison_rows(found)
            else:
                lines.append("No pair of conditions has values at a common point yet.")
            lines.append("")
    return lines


def _figures() -> list[str]:
    lines = [
        "## Figures",
        "",
        "The paper's four panels ([PDF](figure.pdf), [SVG](figure.svg)):",
        "",
        "![the paper's four panels](figure.png)",
        "",
    ]
    for figure in FIGURES:
        lines += [f"![{figure.title}]({figure.filename})", ""]
    return lines


def _data(conditions: Sequence[Condition]) -> list[str]:
    keys = ", ".join(conditions[0].keys)
    with_keys = f" ({keys})" if keys else ""
    return [
        "## Data",
        "",
        "`generations.csv`: one row per run and generation: run id, name, seed, status, "
        f"condition and its keys{with_keys}, then the generation's evaluations so far, best, "
        "mean and standard deviation of the population's fitness, best fitness so far, "
        "`diversity` (zss) and `diversity_paper` (the paper's top-down TED; empty until "
        "computed, and for generations recorded before it was stored), full precision.",
        "",
    ]


def summary_markdown(
    dataset: Dataset, conditions: Sequence[Condition], *, stacks: Stacks | None = None
) -> str:
    """The Markdown text of ``summary.md``; with ``stacks`` (each run's recorded stack, by
    id) it names the physics that simulated the runs and says where a condition mixes
    physics stacks."""
    if not conditions:
        raise ValueError("conditions: need at least one condition")
    lines = [
        *_header(dataset, conditions),
        *(_physics(conditions, stacks) if stacks is not None else []),
        *_conditions_table(conditions),
        *_comparisons(conditions),
        *_figures(),
        *_data(conditions),
    ]
    return "\n".join(lines).rstrip("\n") + "\n"
