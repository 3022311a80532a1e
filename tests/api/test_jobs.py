"""``/jobs``: a post-hoc job made over the API is the one the command line makes, listed
with its progress, read and cancelled; bad input is a 422 naming the field, and a job
above the cost threshold needs ``confirm``."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.jobs import JobCoordinator
from tests.api.conftest import drive_all, launch


@pytest.fixture
def run_id(client: TestClient, sessions: db.SessionFactory) -> int:
    run = launch(client)
    drive_all(sessions)
    return int(run["id"])


def _post(client: TestClient, **body: Any) -> Any:
    return client.post("/jobs", json=body)


def test_post_makes_a_queued_job_of_the_last_population(
    client: TestClient, sessions: db.SessionFactory, run_id: int
) -> None:
    response = _post(client, runs=[run_id], samples=3, seed=4)
    assert response.status_code == 201, response.text
    job = response.json()
    assert (job["kind"], job["status"], job["tasks"], job["tasks_done"]) == (
        "posthoc",
        "queued",
        4,
        0,
    )
    assert job["config"]["samples"] == 3 and job["config"]["generation"] == "last"
    assert job["cost"]["evaluations"] == 12 and job["cost"]["cpu_hours"] > 0
    assert (job["source_run_id"], job["max_evaluations"]) == (run_id, 12)
    with sessions() as session:
        tasks = db.job_tasks(session, job["id"])
    assert [t.source_run_id for t in tasks] == [run_id] * 4


def test_list_and_read_show_progress(
    client: TestClient, sessions: db.SessionFactory, run_id: int
) -> None:
    first = _post(client, runs=[run_id], samples=2).json()
    second = _post(client, runs=[run_id], samples=2, generation=0).json()
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(first["id"])
    listed = client.get("/jobs").json()
    assert [j["id"] for j in listed] == [first["id"], second["id"]]
    assert [(j["status"], j["tasks_done"], j["fraction_done"]) for j in listed] == [
        ("finished", 4, 1.0),
        ("queued", 0, 0.0),
    ]
    one = client.get(f"/jobs/{first['id']}").json()
    assert one["evaluations"] == 8 and one["cost"] is None
    assert client.get("/jobs/999").status_code == 404


def test_cancel_ends_a_queued_job(client: TestClient, run_id: int) -> None:
    job = _post(client, runs=[run_id], samples=2).json()
    response = client.post(f"/jobs/{job['id']}/cancel")
    assert response.status_code == 200 and response.json()["status"] == "cancelled"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"samples": 0}, "samples"),
        ({"generation": "first"}, "generation"),
        ({"generation": 7}, "generation"),
        ({"runs": [999]}, "runs"),
        ({"study": 1}, "runs"),
        ({"samples": 100_000}, "confirm"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_input_is_a_422_naming_the_field(
    client: TestClient, sessions: db.SessionFactory, run_id: int, body: dict[str, Any], field: str
) -> None:
    response = _post(client, **{"runs": [run_id], **body})
    assert response.status_code == 422, response.text
    locations = [error["loc"] for error in response.json()["detail"]]
    assert any(field in loc for loc in locations), locations
    with sessions() as session:
        assert db.list_jobs(session) == []
