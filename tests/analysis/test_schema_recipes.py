"""docs/schema.md's recipes run as written, on SQLite and PostgreSQL, against a real study.

Each ```python block is executed on its own (a fresh namespace, in a directory of its own
holding the database as ``robofarm.sqlite``, the name the recipes use); on PostgreSQL the
one URL each recipe names is replaced by the test database's, nothing else. Each
```sql block runs on PostgreSQL, and on SQLite too unless it uses what the page lists as
PostgreSQL-only, so that the page's claim about SQLite is checked as well.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import matplotlib
import pytest
from sqlalchemy import text

from robofarm import db

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "schema.md"
URL = "sqlite:///robofarm.sqlite"
EXTRA = "# pip install -c requirements.lock -e '.[analysis]'"
POSTGRES_ONLY = ("::", "LATERAL", "@>", "percentile_cont", "stddev_samp")
"""What docs/schema.md says must be rewritten for SQLite."""


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)


RECIPES = _blocks("python")
QUERIES = _blocks("sql")


def test_the_page_has_its_recipes_and_each_names_its_extra() -> None:
    assert len(RECIPES) >= 7 and len(QUERIES) >= 10
    for recipe in RECIPES:
        assert recipe.startswith(EXTRA + "\n"), recipe.splitlines()[0]
        assert recipe.count(URL) == 1, "each recipe names the database once"
    assert sum("analysis.load(" in recipe for recipe in RECIPES) >= 6
    assert any("pd.read_sql(" in recipe for recipe in RECIPES)  # and one raw SQL recipe
    assert "pip install -c requirements.lock -e '.[analysis]'" in PAGE.read_text(encoding="utf-8")


def _run(recipe: str, directory: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(directory)
    try:
        exec(compile(recipe, f"{PAGE}:recipe", "exec"), {"__name__": "__recipe__"})
    finally:
        plt.close("all")


@pytest.mark.parametrize("index", range(len(RECIPES)))
def test_recipe_runs_on_sqlite(
    index: int, frames_sqlite_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shutil.copyfile(frames_sqlite_url.removeprefix("sqlite:///"), tmp_path / "robofarm.sqlite")
    _run(RECIPES[index], tmp_path, monkeypatch)
    figures = {path.name for path in tmp_path.glob("*.png")}
    for name in re.findall(r'savefig\("([^"]+)"\)', RECIPES[index]):
        assert name in figures


@pytest.mark.postgres
@pytest.mark.parametrize("index", range(len(RECIPES)))
def test_recipe_runs_on_postgres(
    index: int, frames_postgres_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _run(RECIPES[index].replace(URL, frames_postgres_url), tmp_path, monkeypatch)
    assert not (tmp_path / "robofarm.sqlite").exists()


def _statements(query: str) -> list[str]:
    return [part.strip() for part in query.split(";") if part.strip()]


def _run_queries(url: str, queries: list[str]) -> int:
    engine = db.make_engine(url)
    ran = 0
    try:
        with engine.connect() as connection:
            for query in queries:
                for statement in _statements(query):
                    connection.execute(text(statement.replace(":", r"\:"))).fetchall()
                    ran += 1
    finally:
        engine.dispose()
    return ran


@pytest.mark.postgres
def test_every_query_runs_on_postgres(frames_postgres_url: str) -> None:
    assert _run_queries(frames_postgres_url, QUERIES) == len(
        [s for q in QUERIES for s in _statements(q)]
    )


def test_the_queries_not_listed_as_postgres_only_run_on_sqlite(frames_sqlite_url: str) -> None:
    portable = [q for q in QUERIES if not any(word in q for word in POSTGRES_ONLY)]
    assert len(portable) >= 8
    _run_queries(frames_sqlite_url, portable)
