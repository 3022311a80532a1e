"""``GET /health`` and what the service answers when its database is gone."""

from __future__ import annotations

from fastapi.testclient import TestClient

from robofarm import db
from robofarm.api import create_app


def test_health_reports_ok_and_the_dialect(client: TestClient, database_url: str) -> None:
    response = client.get("/health")
    assert response.status_code == 200
    dialect = "sqlite" if database_url.startswith("sqlite") else "postgresql"
    assert response.json() == {"status": "ok", "database": dialect}


def test_an_unreachable_database_is_503_naming_it_not_500(sqlite_url: str) -> None:
    app = create_app(database_url=sqlite_url)
    gone = db.make_engine("postgresql+psycopg://nobody@127.0.0.1:1/none")
    app.state.sessions = db.session_factory(gone)  # as if the server died after start-up
    with TestClient(app) as client:
        for path in ("/health", "/runs", "/runs/1"):
            response = client.get(path)
            assert response.status_code == 503, path
            assert response.json()["detail"].startswith("database unavailable: "), path
    gone.dispose()


def test_openapi_documents_every_endpoint(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    assert set(paths) == {
        "/health",
        "/runs",
        "/runs/{run_id}",
        "/runs/{run_id}/generations",
        "/runs/{run_id}/best",
        "/runs/{run_id}/cancel",
        "/runs/{run_id}/robots",
        "/runs/{run_id}/robots/{robot_id}",
        "/runs/{run_id}/robots/{robot_id}/samples",
        "/runs/{run_id}/robots/{robot_id}/mjcf",
        "/runs/{run_id}/robots/{robot_id}/image.png",
        "/runs/{run_id}/robots/{robot_id}/video.mp4",
        "/runs/{run_id}/charts/{name}.svg",
        "/runs/{run_id}/robots/{robot_id}/charts/{name}.svg",
        "/studies/{study_id}/charts/{name}.svg",
        "/studies",
        "/studies/{study_id}",
        "/studies/{study_id}/cancel",
        "/studies/{study_id}/curves",
        "/jobs",
        "/jobs/{job_id}",
        "/jobs/{job_id}/cancel",
    }
    assert set(paths["/runs"]) == {"get", "post"}
    assert set(paths["/jobs"]) == {"get", "post"}
    mjcf = paths["/runs/{run_id}/robots/{robot_id}/mjcf"]["get"]["responses"]
    assert set(mjcf["200"]["content"]) == {"application/xml"}  # a file, not JSON
    assert set(mjcf) == {"200", "401", "404", "422"}  # 401: a server with a token
