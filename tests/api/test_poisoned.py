"""A poisoned run never stops the service: refused at the door when it is new, and when
stored (rows of another version, edited by hand) failed with its reason by the coordinator,
which goes on with the others, and answered with a 409 by the API, never a 500."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from robofarm import db, robot
from tests.api.conftest import drive_all, launch
from tests.conftest import TINY


def test_a_body_over_the_size_cap_is_refused_naming_the_field(client: TestClient) -> None:
    response = client.post("/runs", json={"overrides": {"min_initial_size": 21, "max_size": 25}})
    assert response.status_code == 422
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", "overrides", "max_size"]
    assert "must be at most 20, the body size cap" in error["msg"]


def test_two_budgets_are_refused(client: TestClient) -> None:
    response = client.post("/runs", json={"overrides": {"generations": 2, "max_evaluations": 100}})
    assert response.status_code == 422
    assert "set one budget, not both" in response.json()["detail"][0]["msg"]


def _poison(sessions: db.SessionFactory) -> tuple[int, int]:
    """A stored run whose config does not read back, and a finished-looking robot whose
    genome is JSON but no genome, in a run that does read back."""
    with sessions() as session:
        bad_config = db.create_run(session, config={**TINY, "population_size": "many"}, seed=1)
        bad_genome = db.create_run(session, config={**TINY, "max_size": 20}, seed=2)
        db.add_robots(
            session,
            bad_genome,
            [db.NewRobot(robot_id=0, parent_id=None, generation=0, genome='{"core": 7}')],
        )
        db.set_run_status(session, bad_genome, "failed", error="poisoned by hand")
        session.commit()
    return bad_config, bad_genome


def test_a_poisoned_run_fails_with_its_reason_and_the_others_are_driven(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    bad_config, bad_genome = _poison(sessions)
    good = launch(client)["id"]
    assert drive_all(sessions) == 1  # the good run; the poisoned one did not stop the loop
    with sessions() as session:
        poisoned = db.get_run(session, bad_config)
        finished = db.get_run(session, good)
    assert poisoned is not None and finished is not None
    assert poisoned.status == "failed" and finished.status == "finished"
    assert poisoned.error is not None and "population_size" in poisoned.error
    assert client.get(f"/runs/{good}").status_code == 200
    # The API answers every poisoned resource with a 409 and the reason.
    progress = client.get(f"/runs/{bad_config}")
    assert progress.status_code == 409, progress.text
    assert "population_size" in progress.json()["detail"]
    assert client.get("/runs").status_code == 200
    for path in ("", "/mjcf", "/samples"):
        response = client.get(f"/runs/{bad_genome}/robots/0{path}")
        assert response.status_code in (200, 409), (path, response.text)
    mjcf = client.get(f"/runs/{bad_genome}/robots/0/mjcf")
    assert mjcf.status_code == 409 and "format: must be" in mjcf.json()["detail"]


def test_a_run_whose_robots_all_fail_to_build_fails_with_the_reason(
    client: TestClient, sessions: db.SessionFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(_: str) -> robot.Genome:
        raise robot.GenomeError("core", "cannot be built here")

    run_id = launch(client)["id"]
    monkeypatch.setattr("robofarm.worker.task.robot.loads", broken)
    assert drive_all(sessions) == 0
    with sessions() as session:
        run = db.get_run(session, run_id)
    assert run is not None and run.status == "failed"
    assert run.error is not None and "none of the 4 robots of generation 0" in run.error
    assert "core: cannot be built here" in run.error
    assert json.loads(client.get(f"/runs/{run_id}").text)["status"] == "failed"
