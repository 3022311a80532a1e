"""The learning-budget figure (``robofarm budget-study``): how much of its best a robot's
learning has found after each sample, per group, and how many samples reach 50 % and 90 %.

Per task, the curve is the best fitness so far after each sample divided by the task's
own maximum (the best of all its samples), so 1.0 is where that robot's learning ends up.
A task stops early (``patience``), so its curve is padded after its last sample with its
final value, 1.0, up to the study's ``max_samples``: a stopped robot has found its best.

The rule for a maximum <= 0: such a task is **excluded** (and counted). The fitness is
displacement; a robot whose best is 0 never moved, and no fraction of 0 means anything;
shifting by the minimum instead would make every curve start at 0 whatever the first
sample did, hiding exactly what the evolved first sample is for. With a positive maximum
an early best below 0 gives a negative relative value, kept as it is.

Per group, each sample index's mean and standard deviation (n - 1; 0 for one task) over
its tasks. "Samples to 50 %" is the first sample count (x0 is sample 1) at which the
group's mean relative performance is at least 0.5 (None where it never is).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from robofarm import db
from robofarm.analysis.plots import figure_bytes

__all__ = [
    "BUDGET_FILES",
    "LEVELS",
    "BudgetGroup",
    "BudgetStudy",
    "budget_files",
    "budget_groups",
    "budget_markdown",
    "load_budget",
    "relative_curve",
    "samples_to_reach",
]

FloatArray = NDArray[np.float64]
BUDGET_FILES: Final = ("budget.pdf", "budget.png", "budget.svg")
LEVELS: Final = (0.5, 0.9)
_ORDER: Final = ("random", "evolved-own-first", "evolved-random-first")
_LABELS: Final = {
    "random": "random robots",
    "evolved-own-first": "evolved robots, evolved controller first",
    "evolved-random-first": "evolved robots, random controller first",
}


def relative_curve(fitnesses: Sequence[float], length: int) -> FloatArray | None:
    """Best so far over the task's own maximum after each sample, padded with its final
    value to ``length`` samples; None when the maximum is <= 0 (excluded)."""
    if not fitnesses:
        return None
    if len(fitnesses) > length:
        raise ValueError(f"fitnesses: {len(fitnesses)} samples, more than length {length}")
    best = np.maximum.accumulate(np.asarray(fitnesses, dtype=np.float64))
    top = float(best[-1])
    if top <= 0.0:
        return None
    padded = np.full(length, best[-1])
    padded[: best.size] = best
    curve: FloatArray = padded / top
    return curve


def samples_to_reach(mean: FloatArray, level: float) -> int | None:
    """The first sample count (1-based) at which ``mean`` is at least ``level``."""
    reached = np.flatnonzero(mean >= level)
    return None if reached.size == 0 else int(reached[0]) + 1


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetGroup:
    """One group's curves summarised: ``tasks`` counted, ``excluded`` of them (max <= 0),
    the mean and standard deviation per sample of the rest, and samples to each level."""

    group: str
    tasks: int
    excluded: int
    mean: FloatArray
    std: FloatArray
    mean_samples_used: float

    def reach(self, level: float) -> int | None:
        return samples_to_reach(self.mean, level) if self.tasks > self.excluded else None


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetStudy:
    job_id: int
    max_samples: int
    patience: int
    physics: str
    duration: float
    groups: tuple[BudgetGroup, ...]


def budget_groups(
    groups: Sequence[str], samples: Mapping[int, Sequence[float]], length: int
) -> tuple[BudgetGroup, ...]:
    """Each group's summary; ``groups[idx]`` is task ``idx``'s group and ``samples[idx]``
    its fitnesses in order (a task absent from ``samples``, one that failed, is left out)."""
    out = []
    present = [g for g in _ORDER if g in groups] + sorted(set(groups) - set(_ORDER))
    for group in present:
        members = [idx for idx, g in enumerate(groups) if g == group and idx in samples]
        curves = [relative_curve(samples[idx], length) for idx in members]
        kept = [c for c in curves if c is not None]
        if kept:
            stack = np.vstack(kept)
            mean = stack.mean(axis=0)
            std = stack.std(axis=0, ddof=1) if len(kept) > 1 else np.zeros(length)
        else:
            mean = std = np.full(length, np.nan)
        used = [len(samples[idx]) for idx in members]
        out.append(
            BudgetGroup(
                group=group,
                tasks=len(members),
                excluded=len(members) - len(kept),
                mean=mean,
                std=std,
                mean_samples_used=float(np.mean(used)) if used else float("nan"),
            )
        )
    return tuple(out)


def load_budget(sessions: db.SessionFactory, job_id: int | None = None) -> BudgetStudy | None:
    """Budget study ``job_id`` (its tasks done so far, whatever its status), or without
    it the latest (highest id) finished one; None where there is none. Raises
    ValueError naming ``job`` for a job that is not a budget study."""
    with sessions() as session:
        if job_id is None:
            jobs = db.list_jobs(session, status="finished")
            finished = [j for j in jobs if j.kind == "budget"]
            if not finished:
                return None
            job = finished[-1]
        else:
            found = db.get_job(session, job_id)
            if found is None:
                raise db.NotFoundError(f"job: no job {job_id}")
            if found.kind != "budget":
                raise ValueError(f"job: job {job_id} is a {found.kind} job, not a budget study")
            job = found
        tasks = db.job_tasks(session, job.id, status="done")
        samples = {
            t.idx: [s.fitness for s in db.job_samples(session, job.id, t.idx)] for t in tasks
        }
    config = job.config
    length = int(config["max_samples"])
    return BudgetStudy(
        job_id=job.id,
        max_samples=length,
        patience=int(config["patience"]),
        physics=str(config["physics"]),
        duration=float(config["duration"]),
        groups=budget_groups([str(g) for g in config["groups"]], samples, length),
    )


def _count(value: int | None) -> str:
    return "never" if value is None else str(value)


def budget_markdown(study: BudgetStudy) -> str:
    """The summary's section: per group, its robots and the samples to 50 % and 90 %."""
    lines = [
        "## Learning budget (samples to reach a share of each robot's best)",
        "",
        f"Budget study job {study.job_id}: Bayesian optimisation until {study.patience} "
        f"samples in a row bring no new best (at most {study.max_samples}), under "
        f"{study.physics}, {study.duration:g} s. Relative performance is a robot's best so "
        "far over its own maximum; robots whose maximum is <= 0 (they never moved) are "
        "excluded. Figure: budget.pdf, .png, .svg.",
        "",
        "| group | robots | excluded | mean samples used | samples to 50 % | samples to 90 % |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for g in study.groups:
        lines.append(
            f"| {g.group} | {g.tasks} | {g.excluded} | {g.mean_samples_used:.1f} | "
            f"{_count(g.reach(0.5))} | {_count(g.reach(0.9))} |"
        )
    return "\n".join(lines) + "\n"


def budget_figure(study: BudgetStudy) -> Figure:
    """Mean relative performance against samples per group, +- one standard deviation."""
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    ax = figure.subplots()
    x = np.arange(1, study.max_samples + 1)
    for g in study.groups:
        if g.tasks == g.excluded:
            continue
        label = f"{_LABELS.get(g.group, g.group)} (n = {g.tasks - g.excluded})"
        (line,) = ax.step(x, g.mean, where="post", label=label)
        ax.fill_between(
            x, g.mean - g.std, g.mean + g.std, step="post", alpha=0.2, color=line.get_color()
        )
    for level in LEVELS:
        ax.axhline(level, color="grey", linewidth=0.6, linestyle=":")
    ax.set_xlim(1, study.max_samples)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("samples (x0 is the first)")
    ax.set_ylabel("best so far / robot's maximum")
    ax.set_title("Learning budget: mean relative performance, ± one standard deviation")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right", fontsize=8)
    return figure


def budget_files(study: BudgetStudy) -> dict[str, bytes]:
    """``budget.pdf``, ``.png`` and ``.svg``, byte-identical for the same data."""
    figure = budget_figure(study)
    return {name: figure_bytes(figure, name.rsplit(".", 1)[1]) for name in BUDGET_FILES}
