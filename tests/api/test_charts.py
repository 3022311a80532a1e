"""``.../charts/{name}.svg``: the dashboard's charts drawn by matplotlib on the server. Each
is SVG with its series as ids, the same bytes for the same rows, and the API starts
without matplotlib, which only a chart's request loads."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.analysis import charts
from robofarm.api import create_app
from robofarm.api.chart_schemas import RobotChart, RunChart, StudyChart
from tests.api.conftest import drive_all, launch, series_drawn
from tests.conftest import TINY


@dataclass(frozen=True)
class Served:
    client: TestClient
    run_id: int
    study_id: int
    queued_id: int


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """One finished TINY run, a finished study of two conditions and a run still queued."""
    url = f"sqlite:///{tmp_path_factory.mktemp('charts') / 'robofarm.sqlite'}"
    with TestClient(create_app(database_url=url)) as client:
        run_id = launch(client, generations=2)["id"]
        design = {
            "name": "tiny",
            "preset": "quick",
            "seeds": [1],
            "base": {k: v for k, v in TINY.items() if k != "learning_budget"},
            "factors": {"learning_budget": [2, 1]},
        }
        study = client.post("/studies", json={"design": design})
        assert study.status_code == 201, study.text
        engine = db.make_engine(url)
        assert drive_all(db.session_factory(engine)) == 3
        engine.dispose()
        queued_id = launch(client)["id"]
        yield Served(client, run_id, study.json()["id"], queued_id)


def _svg(client: TestClient, path: str) -> str:
    response = client.get(path)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "image/svg+xml"
    assert response.content == client.get(path).content  # the same rows, the same bytes
    assert len(response.content) < 60_000
    return response.text


def test_the_names_are_analysis_charts_names() -> None:
    assert tuple(RunChart) == charts.RUN_CHARTS
    assert tuple(RobotChart) == charts.ROBOT_CHARTS
    assert tuple(StudyChart) == charts.STUDY_CHARTS


def test_a_runs_charts_draw_each_series_with_its_axis_labels(served: Served) -> None:
    base = f"/runs/{served.run_id}/charts"
    for name, x_label in (
        ("fitness-generations", "generation"),
        ("fitness-evaluations", "function evaluations"),
    ):
        svg = _svg(served.client, f"{base}/{name}.svg")
        assert {"best", "mean", "best_so_far"} <= series_drawn(svg), name
        assert f">{x_label}<" in svg and ">fitness (m forward)<" in svg, name
    svg = _svg(served.client, f"{base}/diversity.svg")
    assert {"diversity", "diversity_paper"} <= series_drawn(svg)
    assert ">generation<" in svg and ">mean pairwise TED<" in svg


def test_a_run_without_a_generation_says_so(served: Served) -> None:
    svg = _svg(served.client, f"/runs/{served.queued_id}/charts/fitness-generations.svg")
    assert "no data yet" in svg and not {"best", "mean"} & series_drawn(svg)


def test_a_robots_charts_draw_its_lineage_and_learning_curve(served: Served) -> None:
    best = served.client.get(f"/runs/{served.run_id}/best", params={"limit": 1}).json()[0]
    base = f"/runs/{served.run_id}/robots/{best['robot_id']}/charts"
    lineage = _svg(served.client, f"{base}/lineage.svg")
    assert {"lineage", "robot"} <= series_drawn(lineage)
    assert ">generation born<" in lineage and f"robot {best['robot_id']}" in lineage
    learning = _svg(served.client, f"{base}/learning.svg")
    assert {"sample", "best_so_far"} <= series_drawn(learning) and ">sample<" in learning


def test_a_studys_charts_draw_each_condition_and_its_spread(served: Served) -> None:
    base = f"/studies/{served.study_id}/charts"
    for name in charts.STUDY_CHARTS:
        svg = _svg(served.client, f"{base}/{name}.svg")
        assert {"series-0", "series-1"} <= series_drawn(svg), name
        assert "learning_budget=2" in svg and "learning_budget=1" in svg, name
    std = _svg(served.client, f"{base}/fitness-generation.svg")
    ci = _svg(served.client, f"{base}/fitness-generation.svg?band=ci")
    assert std != ci and "95 % CI" in ci and "best fitness so far (m)" in ci


@pytest.mark.parametrize(
    ("path", "status"),
    [
        ("/runs/999/charts/diversity.svg", 404),
        ("/runs/{run}/robots/99999/charts/lineage.svg", 404),
        ("/studies/999/charts/fitness-generation.svg", 404),
        ("/runs/{run}/charts/fitness.svg", 422),
        ("/runs/{run}/robots/0/charts/diversity.svg", 422),
        ("/studies/{study}/charts/lineage.svg", 422),
        ("/studies/{study}/charts/fitness-generation.svg?band=iqr", 422),
    ],
)
def test_an_unknown_owner_is_404_and_an_unknown_chart_422(
    served: Served, path: str, status: int
) -> None:
    url = path.format(run=served.run_id, study=served.study_id)
    assert served.client.get(url).status_code == status


def test_the_api_starts_without_matplotlib(tmp_path: Path) -> None:
    """matplotlib is loaded by a chart's request, not by the app or its routes."""
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    probe = (
        "import sys\n"
        "from robofarm.api import create_app\n"
        "from robofarm.api.routes import api_router\n"
        f"create_app(database_url={url!r})\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'pandas')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"
