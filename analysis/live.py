"""A study's curves while it runs: each condition's mean and spread of best-so-far and of
the paper's diversity, over generations and over evaluations, and the tests at the latest
common point. What the dashboard's study view draws, computed by the same functions as
``robofarm report`` so that the page and the report never disagree.
"""

from __future__ import annotations

import math
from typing import Any, Final, Literal

from sqlalchemy.orm import Session

from robofarm import db
from robofarm.analysis.compare import compare_conditions
from robofarm.analysis.conditions import Condition
from robofarm.analysis.load import RunData, run_data
from robofarm.analysis.stats import Band, evaluation_grid, over_evaluations, over_generations

__all__ = ["CURVE_METRICS", "study_curves"]

CURVE_METRICS: Final = ("best_so_far", "diversity_paper")


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _curve(band: Band, spread: Literal["std", "ci"]) -> dict[str, list[float | None]]:
    if spread == "std":
        low, high = band.mean - band.std, band.mean + band.std
    else:
        low, high = band.low, band.high
    return {
        "x": [float(x) for x in band.x],
        "mean": [_number(v) for v in band.mean],
        "low": [_number(v) for v in low],
        "high": [_number(v) for v in high],
    }


def study_curves(
    session: Session, study: db.StudyRow, *, spread: Literal["std", "ci"] = "std"
) -> dict[str, Any]:
    """Each condition of ``study`` (in design order) with its runs' ids and curves; the
    Mann-Whitney and Wilcoxon tests of best-so-far at the last generation every run of a
    pair reached, Holm-corrected. A condition with no completed generation has no curve."""
    from robofarm.experiments.design import design_of

    design = design_of(study.design)
    runs: dict[str, list[RunData]] = {}
    ids: dict[str, list[int]] = {}
    for run in db.list_runs(session, study_id=study.id):
        ids.setdefault(run.condition or "", []).append(run.id)
        stats = db.generation_stats(session, run.id)
        if stats:
            runs.setdefault(run.condition or "", []).append(run_data(run, stats))
    keys = tuple(design.factors)
    conditions: list[dict[str, Any]] = []
    tested: list[Condition] = []
    for level in design.conditions:
        members = runs.get(level.label, [])
        entry: dict[str, Any] = {"label": level.label, "runs": ids.get(level.label, [])}
        if members:
            condition = Condition(
                keys=keys, values=tuple(level.levels[k] for k in keys), runs=tuple(members)
            )
            tested.append(condition)
            grid = evaluation_grid(condition.runs)
            entry["curves"] = {
                metric: {
                    "generation": _curve(over_generations(condition, metric), spread),
                    "evaluations": _curve(over_evaluations(condition, metric, grid=grid), spread),
                }
                for metric in CURVE_METRICS
            }
        conditions.append(entry)
    tests = [
        {
            "first": c.first,
            "second": c.second,
            "at_generation": c.at,
            "p": c.p,
            "p_holm": c.p_holm,
            "a12": c.a12,
            "pairs": c.pairs,
            "paired_p": _number(c.paired_p),
        }
        for c in compare_conditions(tested, metric="best_so_far", axis="generation")
    ]
    return {"id": study.id, "spread": spread, "conditions": conditions, "tests": tests}
