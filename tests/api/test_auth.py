"""Bearer-token authentication over HTTP: every mutating endpoint needs the token (found
by walking the app's routes, so a new one cannot be left open), reads are open unless
``auth_reads``, the page loads without it, and an app without a token is as before."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from robofarm.api import create_app
from robofarm.api.auth import READ_METHODS
from tests.api.test_studies import _design
from tests.conftest import TINY

TOKEN = "s3cret-token-for-tests"
GOOD = {"Authorization": f"Bearer {TOKEN}"}
WRONG = [
    {},
    {"Authorization": "Bearer wrong"},
    {"Authorization": f"Bearer {TOKEN}x"},
    {"Authorization": f"Basic {TOKEN}"},
    {"Authorization": TOKEN},
]

RUN = {"preset": "quick", "overrides": TINY, "seed": 3}

DOCS_ASSET = "/docs/static/swagger-ui.css"
NOT_IN_THE_SCHEMA = [
    ("GET", "/"),
    ("GET", "/static/{name}"),
    ("GET", "/openapi.json"),
    ("GET", "/docs"),
    ("GET", "/redoc"),
    ("GET", "/docs/static/{asset}"),
]
"""The routes the schema does not list: the dashboard's, and the docs pages' (api.docs)."""


def _queued_run(client: TestClient) -> int:
    response = client.post("/runs", json=RUN, headers=GOOD)
    assert response.status_code == 201, response.text
    run_id: int = response.json()["id"]
    return run_id


def _queued_study(client: TestClient) -> int:
    response = client.post("/studies", json={"design": _design()}, headers=GOOD)
    assert response.status_code == 201, response.text
    study_id: int = response.json()["id"]
    return study_id


def _finished_run(client: TestClient) -> int:
    from tests.coordinator.job_helpers import finished_run

    return finished_run(client.app.state.sessions)  # type: ignore[attr-defined]


def _queued_job(client: TestClient) -> int:
    body = {"runs": [_finished_run(client)], "samples": 2}
    response = client.post("/jobs", json=body, headers=GOOD)
    assert response.status_code == 201, response.text
    job_id: int = response.json()["id"]
    return job_id


MUTATIONS: dict[tuple[str, str], Callable[[TestClient], tuple[str, dict[str, Any] | None, int]]] = {
    ("POST", "/runs"): lambda c: ("/runs", RUN, 201),
    ("POST", "/runs/{run_id}/cancel"): lambda c: (f"/runs/{_queued_run(c)}/cancel", None, 200),
    ("POST", "/studies"): lambda c: ("/studies", {"design": _design()}, 201),
    ("POST", "/jobs"): lambda c: ("/jobs", {"runs": [_finished_run(c)], "samples": 2}, 201),
    ("POST", "/jobs/{job_id}/cancel"): lambda c: (f"/jobs/{_queued_job(c)}/cancel", None, 200),
    ("POST", "/studies/{study_id}/cancel"): lambda c: (
        f"/studies/{_queued_study(c)}/cancel",
        None,
        200,
    ),
}
"""Every mutating endpoint: a valid request (path, body) and its success status."""


def _routes(client: TestClient) -> list[tuple[str, str]]:
    """Every operation of the app (from its OpenAPI schema, which holds every route but
    the page's and the docs', listed here by hand)."""
    schema = client.get("/openapi.json", headers=GOOD)
    paths: dict[str, dict[str, Any]] = schema.json()["paths"]
    found = [(method.upper(), path) for path, ops in paths.items() for method in ops]
    return [*found, *NOT_IN_THE_SCHEMA]


@pytest.fixture
def guarded(sqlite_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(database_url=sqlite_url, api_token=TOKEN)) as client:
        yield client


@pytest.fixture
def closed(sqlite_url: str) -> Iterator[TestClient]:
    app = create_app(database_url=sqlite_url, api_token=TOKEN, auth_reads=True)
    with TestClient(app) as client:
        yield client


def test_every_mutating_endpoint_is_listed_here(guarded: TestClient) -> None:
    mutating = {(m, p) for m, p in _routes(guarded) if m not in READ_METHODS}
    assert mutating == set(MUTATIONS), "a new mutating endpoint: add it to MUTATIONS"


@pytest.mark.parametrize(("method", "template"), sorted(MUTATIONS))
def test_a_mutation_needs_the_token(guarded: TestClient, method: str, template: str) -> None:
    path, body, success = MUTATIONS[(method, template)](guarded)
    for headers in WRONG:
        response = guarded.request(method, path, json=body, headers=headers)
        assert response.status_code == 401, (headers, response.text)
        assert response.headers["www-authenticate"] == "Bearer"
        assert "token" in response.json()["detail"]
    response = guarded.request(method, path, json=body, headers=GOOD)
    assert response.status_code == success, response.text


def test_a_refused_launch_writes_nothing(guarded: TestClient) -> None:
    assert guarded.post("/runs", json=RUN).status_code == 401
    assert guarded.get("/runs").json() == []


def _reads(client: TestClient, run_id: int, study_id: int) -> list[str]:
    """A concrete URL for every read endpoint (GET), the page's included."""
    values = {
        "{run_id}": str(run_id),
        "{study_id}": str(study_id),
        "{robot_id}": "0",
        "{name}": "dashboard.js",
        "{asset}": "swagger-ui.css",
    }
    urls = []
    for method, path in _routes(client):
        if method != "GET":
            continue
        for key, value in values.items():
            path = path.replace(key, value)
        urls.append(path)
    return urls


def test_reads_are_open_by_default(guarded: TestClient) -> None:
    run_id, study_id = _queued_run(guarded), _queued_study(guarded)
    for url in _reads(guarded, run_id, study_id):
        response = guarded.get(url)
        assert response.status_code != 401, url
    assert guarded.get("/runs").status_code == 200


def test_auth_reads_closes_every_read_but_the_page_and_health(closed: TestClient) -> None:
    """The docs pages and the schema are reads too; only the files of the two pages (the
    dashboard's, Swagger UI's and ReDoc's: no data) and /health stay open."""
    run_id, study_id = _queued_run(closed), _queued_study(closed)
    open_paths = {"/", "/static/dashboard.js", "/health", DOCS_ASSET}
    for url in _reads(closed, run_id, study_id):
        if url in open_paths:
            continue
        response = closed.get(url)
        assert response.status_code == 401, url
        assert response.headers["www-authenticate"] == "Bearer"
        assert closed.get(url, headers=GOOD).status_code != 401, url
    assert closed.get("/runs", headers=GOOD).status_code == 200
    assert closed.get("/").status_code == 200
    assert closed.get("/static/dashboard.js").status_code == 200
    assert closed.get("/health").status_code == 200
    assert closed.get(DOCS_ASSET).status_code == 200
    for docs in ("/docs", "/redoc", "/openapi.json"):
        assert closed.get(docs).status_code == 401, docs
        assert closed.get(docs, headers=GOOD).status_code == 200, docs


def test_the_docs_are_open_when_reads_are(guarded: TestClient) -> None:
    for docs in ("/docs", "/redoc", "/openapi.json", DOCS_ASSET):
        assert guarded.get(docs).status_code == 200, docs


def test_without_a_token_nothing_is_asked(sqlite_url: str) -> None:
    with TestClient(create_app(database_url=sqlite_url)) as client:
        assert client.post("/runs", json=RUN).status_code == 201


def test_an_empty_token_is_refused(sqlite_url: str) -> None:
    with pytest.raises(ValueError, match="api_token: empty"):
        create_app(database_url=sqlite_url, api_token="  ")


def test_the_schema_documents_the_401(guarded: TestClient) -> None:
    schema = guarded.get("/openapi.json").json()
    assert "401" in schema["paths"]["/runs"]["post"]["responses"]
