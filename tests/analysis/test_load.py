"""Loading runs from a database: exactly the rows ``db`` has, and clear refusals."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm import db
from robofarm.analysis import format_run_ids, load_dataset, parse_run_ids
from tests.analysis.conftest import stats_of


def test_parse_run_ids_reads_lists_and_ranges() -> None:
    assert parse_run_ids("1,2,5-9") == [1, 2, 5, 6, 7, 8, 9]
    assert parse_run_ids(" 3 , 1,1-2 ") == [1, 2, 3]
    assert parse_run_ids("7") == [7]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x", "--runs: 'x': expected run ids like 1,2,5-9"),
        ("1,,2", "--runs: '': expected run ids like 1,2,5-9"),
        ("1,", "--runs: '': expected run ids like 1,2,5-9"),
        ("-3", "--runs: '-3': expected run ids like 1,2,5-9"),
        ("1-2-3", "--runs: '1-2-3': expected run ids like 1,2,5-9"),
        ("9-5", "--runs: '9-5': a range must go upwards, like 5-9"),
    ],
)
def test_parse_run_ids_names_the_bad_item(text: str, message: str) -> None:
    with pytest.raises(ValueError) as error:
        parse_run_ids(text)
    assert str(error.value) == message


@given(st.sets(st.integers(min_value=0, max_value=500), min_size=1))
def test_format_run_ids_round_trips(ids: set[int]) -> None:
    text = format_run_ids(ids)
    assert parse_run_ids(text) == sorted(ids)
    assert len(text.split(",")) <= len(ids)


def test_a_dataset_holds_exactly_the_rows_db_returns(study_url: str) -> None:
    dataset = load_dataset(study_url)
    rows = stats_of(study_url)
    assert [run.id for run in dataset.runs] == sorted(rows) == [1, 2, 3, 4]
    assert dataset.without_generations == ()
    for run in dataset.runs:
        stats = rows[run.id]
        assert run.generation.tolist() == [s.generation for s in stats] == [0, 1, 2]
        assert run.evaluations.tolist() == [s.evaluations for s in stats]
        assert run.best_so_far.tolist() == [s.best_so_far for s in stats]
        assert run.best.tolist() == [s.best for s in stats]
        assert run.mean.tolist() == [s.mean for s in stats]
        assert run.diversity.tolist() == [s.diversity for s in stats]
        assert run.diversity_paper.tolist() == [s.diversity_paper for s in stats]
        assert np.isfinite(run.diversity_paper).all()  # stored for every generation
        assert run.status == "finished" and not run.in_progress


def test_a_selection_loads_only_those_runs(study_url: str) -> None:
    assert [run.id for run in load_dataset(study_url, run_ids=[4, 1]).runs] == [1, 4]


def test_runs_without_a_generation_are_left_out_and_listed(unfinished_url: str) -> None:
    dataset = load_dataset(unfinished_url)
    assert [run.id for run in dataset.runs] == [1, 2, 3, 4, 5]
    assert dataset.without_generations == (6,)
    running = dataset.runs[-1]
    assert running.status == "running" and running.in_progress
    assert running.generation.tolist() == [0, 1]


def test_unknown_run_ids_are_named(study_url: str) -> None:
    with pytest.raises(ValueError, match=rf"^--runs: no run 9 in {re.escape(study_url)}$"):
        load_dataset(study_url, run_ids=[1, 9])
    with pytest.raises(ValueError, match=rf"^--runs: no runs 7, 8 in {re.escape(study_url)}$"):
        load_dataset(study_url, run_ids=[7, 8])


def test_selected_runs_with_nothing_yet_are_refused(unfinished_url: str) -> None:
    with pytest.raises(ValueError, match=r"^--runs: 6: no completed generation"):
        load_dataset(unfinished_url, run_ids=[6])


def test_databases_without_generations_are_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    missing = tmp_path / "typo.sqlite"
    with pytest.raises(ValueError, match=r"^--db: .*typo.sqlite: no such file \(`robofarm run"):
        load_dataset(f"sqlite:///{missing}")
    assert not missing.exists()  # a report never creates a database

    blank = tmp_path / "blank.sqlite"
    blank.touch()
    with pytest.raises(ValueError, match=r"^--db: .*not a robofarm database"):
        load_dataset(f"sqlite:///{blank}")

    url = f"sqlite:///{tmp_path / 'empty.sqlite'}"
    engine = db.make_engine(url)
    db.migrate(engine)
    with pytest.raises(ValueError, match=r"^--db: .*: no runs \(start one with `robofarm run --db"):
        load_dataset(url)
    with db.session_factory(engine)() as session:
        db.create_run(session, config={"seed": 0}, seed=0)
        session.commit()
    engine.dispose()
    with pytest.raises(ValueError, match=r"^--db: .*: no run has a completed generation yet$"):
        load_dataset(url)

    with pytest.raises(ValueError, match=r"^--db: unsupported dialect 'mysql'"):
        load_dataset("mysql://host/db")
