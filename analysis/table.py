"""``generations.csv``: the report's numbers in long form, one row per run and generation.

Long form with the condition's keys as columns is what R, pandas or a spreadsheet groups
and plots without reshaping; floats are written in full (``repr``), so nothing is lost
between the database and the file.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import Final

from robofarm.analysis.conditions import Condition, format_value

__all__ = ["COLUMNS", "generations_csv"]

COLUMNS: Final = (
    "generation",
    "evaluations",
    "best",
    "mean",
    "std",
    "best_so_far",
    "diversity",
    "diversity_paper",
)
"""The per-generation columns, after ``run_id, name, seed, status, condition`` and the
condition's keys."""


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def generations_csv(conditions: Sequence[Condition]) -> str:
    """The CSV text: runs in condition order, then id, then generation."""
    keys = conditions[0].keys if conditions else ()
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run_id", "name", "seed", "status", "condition", *keys, *COLUMNS])
    for condition in conditions:
        values = [format_value(v) for v in condition.values]
        for run in condition.runs:
            head = [run.id, run.name or "", run.seed, run.status, condition.label, *values]
            for index, generation in enumerate(run.generation):
                writer.writerow(
                    [
                        *head,
                        int(generation),
                        int(run.evaluations[index]),
                        *(_number(getattr(run, name)[index]) for name in COLUMNS[2:]),
                    ]
                )
    return buffer.getvalue()
