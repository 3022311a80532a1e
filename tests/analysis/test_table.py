"""generations.csv: one row per run and generation, the condition's keys as columns."""

from __future__ import annotations

import csv
import io

from robofarm.analysis import generations_csv, group_conditions, load_dataset
from tests.analysis.conftest import LABELS, stats_of


def test_one_row_per_run_and_generation_with_the_db_values(study_url: str) -> None:
    rows = stats_of(study_url)
    text = generations_csv(group_conditions(load_dataset(study_url).runs))
    table = list(csv.DictReader(io.StringIO(text)))
    assert list(table[0]) == [
        "run_id",
        "name",
        "seed",
        "status",
        "condition",
        "survivor_selection",
        "learning_budget",
        "generation",
        "evaluations",
        "best",
        "mean",
        "std",
        "best_so_far",
        "diversity",
        "diversity_paper",
    ]
    assert len(table) == sum(len(stats) for stats in rows.values()) == 12
    for row in table:
        stat = rows[int(row["run_id"])][int(row["generation"])]
        assert float(row["best_so_far"]) == stat.best_so_far  # full precision
        assert float(row["diversity"]) == stat.diversity
        assert float(row["diversity_paper"]) == stat.diversity_paper
        assert int(row["evaluations"]) == stat.evaluations
    first = table[0]
    assert (first["condition"], first["survivor_selection"], first["learning_budget"]) == (
        LABELS[0],
        "elitist",
        "1",
    )
    assert [r["run_id"] for r in table[::3]] == ["1", "2", "3", "4"]
