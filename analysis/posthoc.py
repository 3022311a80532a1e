"""The paper's Table 1: each condition's population best before and after post-hoc
learning (``robofarm posthoc``), and the gap between conditions before and after.

The question it answers: were the evolution-only bodies held back by their controllers?
If learning afterwards closes the gap to the learning condition, the bodies were as good
and only their controllers lagged. Per run, "before" is the best recorded fitness of the
post-hoc generation's population (its robots' ``fitness_before``) and "after" the best of
their post-hoc learning; per condition, the mean and the standard deviation (n - 1) over
its runs that have a finished post-hoc job (the latest, when several); between two
conditions, the difference of their means (first minus second).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from robofarm import db
from robofarm.analysis.conditions import Condition

__all__ = [
    "POSTHOC_CSV",
    "ConditionPosthoc",
    "PosthocRun",
    "load_posthoc",
    "posthoc_csv",
    "posthoc_table",
    "table1_markdown",
]

POSTHOC_CSV: Final = "posthoc.csv"


@dataclass(frozen=True, slots=True, kw_only=True)
class PosthocRun:
    run_id: int
    job_id: int
    generation: int
    robots: int
    samples: int
    before: float
    after: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ConditionPosthoc:
    label: str
    runs: tuple[PosthocRun, ...]

    @staticmethod
    def _stats(values: Sequence[float]) -> tuple[float, float]:
        if not values:
            return math.nan, math.nan
        array = np.asarray(values, dtype=np.float64)
        std = float(np.std(array, ddof=1)) if array.size > 1 else math.nan
        return float(np.mean(array)), std

    @property
    def before(self) -> tuple[float, float]:
        """Mean and standard deviation over runs of the population's best before."""
        return self._stats([run.before for run in self.runs])

    @property
    def after(self) -> tuple[float, float]:
        return self._stats([run.after for run in self.runs])


def load_posthoc(sessions: db.SessionFactory, run_ids: Sequence[int]) -> dict[int, PosthocRun]:
    """Each run's before and after from its latest finished post-hoc job."""
    with sessions() as session:
        found = db.posthoc_tasks_of_runs(session, run_ids)
    out: dict[int, PosthocRun] = {}
    for run_id, (job, tasks) in sorted(found.items()):
        before = [t.fitness_before for t in tasks if t.fitness_before is not None]
        after = [t.fitness for t in tasks if t.fitness is not None]
        if not before or not after:
            continue
        out[run_id] = PosthocRun(
            run_id=run_id,
            job_id=job.id,
            generation=max(t.source_generation or 0 for t in tasks),
            robots=len(tasks),
            samples=int(job.config.get("samples", 0)),
            before=max(before),
            after=max(after),
        )
    return out


def posthoc_table(
    conditions: Sequence[Condition], posthoc: Mapping[int, PosthocRun]
) -> list[ConditionPosthoc]:
    """The conditions' post-hoc runs, in the report's condition order (empty: none)."""
    table = [
        ConditionPosthoc(label=c.label, runs=tuple(posthoc[r] for r in c.run_ids if r in posthoc))
        for c in conditions
    ]
    return table if any(c.runs for c in table) else []


def _g(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.4g}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table1_markdown(table: Sequence[ConditionPosthoc]) -> str:
    """The summary's section (empty text when no run has a finished post-hoc job)."""
    if not table:
        return ""
    samples = sorted({run.samples for c in table for run in c.runs})
    lines = [
        "## Post-hoc learning (the paper's Table 1)",
        "",
        "Every robot of a generation's population learned again from its own learned "
        f"controller ({', '.join(f'{s:,}' for s in samples)} samples of Bayesian "
        "optimisation, `robofarm posthoc`). Before: the best recorded fitness of that "
        "population; after: the best after that learning. Mean ± standard deviation "
        "(n − 1) over each condition's runs with a finished post-hoc job.",
        "",
        "| condition | runs | best before | best after | gain |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in table:
        (bm, bs), (am, as_) = c.before, c.after
        ids = ", ".join(str(run.run_id) for run in c.runs) or "-"
        lines.append(
            f"| {_cell(c.label)} | {len(c.runs)} ({ids}) | {_g(bm)} ± {_g(bs)} "
            f"| {_g(am)} ± {_g(as_)} | {_g(am - bm)} |"
        )
    pairs = [(a, b) for i, a in enumerate(table) for b in table[i + 1 :] if a.runs and b.runs]
    if pairs:
        lines += [
            "",
            "Difference between conditions (first minus second, of the means):",
            "",
            "| first | second | difference before | difference after |",
            "| --- | --- | --- | --- |",
        ]
        for a, b in pairs:
            lines.append(
                f"| {_cell(a.label)} | {_cell(b.label)} | {_g(a.before[0] - b.before[0])} "
                f"| {_g(a.after[0] - b.after[0])} |"
            )
    lines += ["", f"Per run: `{POSTHOC_CSV}`.", ""]
    return "\n".join(lines)


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def posthoc_csv(table: Sequence[ConditionPosthoc]) -> str:
    """One row per run: condition, run, job, generation, robots, samples, before, after."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["condition", "run_id", "job_id", "generation", "robots", "samples", "before", "after"]
    )
    for c in table:
        for run in c.runs:
            writer.writerow(
                [
                    c.label,
                    run.run_id,
                    run.job_id,
                    run.generation,
                    run.robots,
                    run.samples,
                    _number(run.before),
                    _number(run.after),
                ]
            )
    return buffer.getvalue()
