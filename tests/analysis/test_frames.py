"""``robofarm.analysis.load``: a real study's database as frames, on SQLite and PostgreSQL.

Every value is checked against what ``db``'s own queries return for the same rows, so a
frame cannot drift from the schema: JSON decoded (not text, which is what a plain
``pandas.read_sql`` gives on SQLite), config flattened, condition, factor levels and seed.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from robofarm import db
from robofarm.analysis import Frames, flatten_config, load
from robofarm.analysis.frames import GENERATION_COLUMNS, INSTALL_HINT, RUN_COLUMNS
from robofarm.experiments.design import condition_label
from robofarm.robot import genome_hinge_count, genome_size, loads
from tests.analysis.conftest import FACTORS, STUDY_SEEDS


@pytest.fixture(
    params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)], scope="module"
)
def frames_url(request: pytest.FixtureRequest) -> str:
    url: str = request.getfixturevalue(f"frames_{request.param}_url")
    return url


def _db_rows(url: str) -> tuple[list[db.RunRow], dict[int, Any], dict[int, list[db.RobotRow]]]:
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            runs = db.list_runs(session)
            stats = {run.id: db.generation_stats(session, run.id) for run in runs}
            robots = {
                run.id: [
                    robot
                    for generation in range(run.generation + 1)
                    for robot in db.robots_of_generation(session, run.id, generation)
                ]
                for run in runs
            }
    finally:
        engine.dispose()
    return runs, stats, robots


def _missing(value: Any) -> bool:
    return value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value))


def test_runs_carry_their_study_condition_seed_and_flattened_config(frames_url: str) -> None:
    frames = load(frames_url)
    runs, _, _ = _db_rows(frames_url)
    assert isinstance(frames, Frames)
    assert frames.factors == tuple(FACTORS)
    assert list(frames.runs.columns[: len(RUN_COLUMNS)]) == list(RUN_COLUMNS)
    assert frames.runs.run_id.tolist() == [run.id for run in runs] == list(range(1, 10))
    conditions = set()
    for run, (_, row) in zip(runs, frames.runs.iterrows(), strict=True):
        assert (row["name"], row.status, row.seed, row.generation, row.evaluations) == (
            run.name,
            run.status,
            run.seed,
            run.generation,
            run.evaluations,
        )
        flat = flatten_config(run.config)
        assert "mutation.sigma" in flat
        for key, value in flat.items():
            cell = row[f"config.{key}"]
            assert (value is None and _missing(cell)) or cell == value, key
        if run.study_id is None:
            assert _missing(row.study_id) and _missing(row.condition) and _missing(row.study)
            assert all(_missing(row[factor]) for factor in FACTORS)
            continue
        levels = {factor: row[factor] for factor in FACTORS}
        assert levels == {factor: flat[factor] for factor in FACTORS}
        assert row.condition == run.condition == condition_label(levels)
        assert (row.study_id, row.study) == (run.study_id, "frames")
        conditions.add(row.condition)
    assert len(conditions) == 4
    study = frames.runs[frames.runs.study_id.notna()]
    assert sorted(study.groupby("condition").seed.apply(sorted).tolist()) == [list(STUDY_SEEDS)] * 4
    assert (frames.runs["config.mutation.sigma"].iloc[:8] == 0.2).all()
    assert str(frames.runs.created_at.dtype).endswith("UTC]")


def test_generations_are_every_stored_statistic(frames_url: str) -> None:
    frames = load(frames_url)
    _, stats, _ = _db_rows(frames_url)
    assert tuple(frames.generations.columns) == GENERATION_COLUMNS
    expected = [(run_id, row) for run_id, rows in stats.items() for row in rows]
    assert len(frames.generations) == len(expected) == 9 * 3
    for (_, got), (run_id, row) in zip(frames.generations.iterrows(), expected, strict=True):
        assert got.run_id == run_id
        for name in GENERATION_COLUMNS[1:]:
            value = getattr(row, name)
            assert (value is None and _missing(got[name])) or got[name] == value, name
    assert frames.generations.diversity_paper.notna().all()


def test_robots_are_every_column_with_json_decoded(frames_url: str) -> None:
    frames = load(frames_url)
    _, _, robots = _db_rows(frames_url)
    expected = [robot for run_id in sorted(robots) for robot in robots[run_id]]
    assert len(frames.robots) == len(expected) == 9 * 12
    assert "genome" not in frames.robots.columns
    for (_, got), robot in zip(frames.robots.iterrows(), expected, strict=True):
        for name in frames.robots.columns:
            value = getattr(robot, name)
            if name == "learned_params":
                assert isinstance(got[name], list) and got[name] == list(value)
                assert all(isinstance(p, float) for p in got[name])
            elif value is None:
                assert _missing(got[name]), name
            else:
                assert got[name] == value, name
    # parent ids stay integers (no NaN floats) so that parents join their children
    assert str(frames.robots.parent_id.dtype) == "Int64"
    children = frames.robots.merge(
        frames.robots[["run_id", "robot_id", "fitness"]].rename(
            columns={"robot_id": "parent_id", "fitness": "parent_fitness"}
        ),
        on=["run_id", "parent_id"],
    )
    assert len(children) == 9 * 8  # every offspring, none of generation 0


def test_genomes_are_asked_for_and_counted_as_the_paper_does(frames_url: str) -> None:
    frames = load(frames_url, run_ids=[1], genomes=True)
    _, _, robots = _db_rows(frames_url)
    assert frames.robots.run_id.unique().tolist() == [1]
    assert frames.robots.genome.tolist() == [robot.genome for robot in robots[1]]
    for _, row in frames.robots.iterrows():
        genome = loads(row.genome)
        assert (row.modules, row.hinges) == (genome_size(genome), genome_hinge_count(genome))


def test_a_selection_reads_only_its_runs(frames_sqlite_url: str) -> None:
    frames = load(frames_sqlite_url, run_ids=[9, 2])
    assert frames.runs.run_id.tolist() == [2, 9]
    assert set(frames.generations.run_id) == set(frames.robots.run_id) == {2, 9}
    study = load(frames_sqlite_url, study_id=1)
    assert study.runs.run_id.tolist() == list(range(1, 9))
    assert set(study.robots.run_id) == set(range(1, 9))
    both = load(frames_sqlite_url, study_id=1, run_ids=[3])
    assert both.runs.run_id.tolist() == [3]
    assert load(frames_sqlite_url, run_ids=[9]).factors == ()


def test_bad_selections_name_the_database(frames_sqlite_url: str) -> None:
    shown = re.escape(frames_sqlite_url)
    with pytest.raises(ValueError, match=rf"^run_ids: no runs 10, 11 in {shown}$"):
        load(frames_sqlite_url, run_ids=[1, 10, 11])
    with pytest.raises(ValueError, match=rf"^study_id: no study 2 in {shown}$"):
        load(frames_sqlite_url, study_id=2)
    with pytest.raises(ValueError, match=rf"^run_ids: no run 9 in study 1 of {shown}$"):
        load(frames_sqlite_url, study_id=1, run_ids=[9])


def test_it_never_creates_or_migrates_a_database(tmp_path: Path) -> None:
    missing = tmp_path / "typo.sqlite"
    with pytest.raises(ValueError, match=r"^url: .*typo\.sqlite: no such file"):
        load(f"sqlite:///{missing}")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="in-memory database holds no runs"):
        load("sqlite://")
    other = tmp_path / "other.sqlite"
    other.touch()
    with pytest.raises(ValueError, match=r"^url: .*other\.sqlite: not a robofarm database"):
        load(f"sqlite:///{other}")
    with pytest.raises(ValueError, match=r"^url: unsupported dialect 'mysql'"):
        load("mysql://user@host/db")


@pytest.mark.postgres
def test_a_missing_postgres_database_is_named() -> None:
    url = "postgresql+psycopg://postgres@127.0.0.1:5432/robofarm_no_such_database"
    with pytest.raises(ValueError, match=rf"^url: {re.escape(url)}: cannot read \("):
        load(url)


def test_without_pandas_the_error_names_the_extra(
    frames_sqlite_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # what `import pandas` sees uninstalled
    with pytest.raises(ImportError, match=re.escape(INSTALL_HINT)):
        load(frames_sqlite_url)
    assert "pip install -c requirements.lock -e '.[analysis]'" in INSTALL_HINT
