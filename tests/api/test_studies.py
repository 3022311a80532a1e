"""``/studies``: create a study in one transaction, list and read its conditions' progress,
cancel it; a bad design is a 422 naming its field and writes nothing."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from tests.api.conftest import drive_all, run_count
from tests.conftest import TINY


def _design(**changes: Any) -> dict[str, Any]:
    design: dict[str, Any] = {
        "name": "tiny",
        "preset": "quick",
        "seeds": [1, 2],
        "base": {k: v for k, v in TINY.items() if k != "learning_budget"},
        "factors": {"survivor_selection": ["elitist", "generational"], "learning_budget": [2, 1]},
    }
    design.update(changes)
    return design


def test_post_creates_every_run_of_the_design(client: TestClient) -> None:
    response = client.post("/studies", json={"design": _design()})
    assert response.status_code == 201, response.text
    study = response.json()
    assert (study["name"], study["status"], study["runs"]) == ("tiny", "queued", 8)
    assert [c["label"] for c in study["conditions"]][:2] == [
        "survivor_selection=elitist, learning_budget=2",
        "survivor_selection=elitist, learning_budget=1",
    ]
    first = study["conditions"][0]
    assert [run["seed"] for run in first["runs"]] == [1, 2]
    assert first["levels"] == {"survivor_selection": "elitist", "learning_budget": 2}
    # the run's own view names its study and condition
    runs = client.get("/runs").json()
    assert len(runs) == 8
    assert {(r["study_id"], r["condition"]) for r in runs[:2]} == {(study["id"], first["label"])}
    assert client.get("/studies").json()[0]["id"] == study["id"]
    assert client.get(f"/studies/{study['id']}").json()["conditions"] == study["conditions"]


def test_a_bad_level_is_422_naming_the_field_and_writes_nothing(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    bad = _design(factors={"learning_budget": [2, 0]})
    response = client.post("/studies", json={"design": bad})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert detail["loc"] == ["body", "design", "factors", "learning_budget"]
    assert "level 0" in detail["msg"]
    assert run_count(sessions) == 0
    assert client.get("/studies").json() == []
    both = client.post("/studies", json={"preset": "paper-study", "design": _design()})
    assert both.status_code == 422
    assert client.post("/studies", json={"preset": "nope"}).status_code == 422


def test_paper_study_needs_confirm_and_says_its_cost(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    refused = client.post("/studies", json={"preset": "paper-study"})
    assert refused.status_code == 422
    (error,) = refused.json()["detail"]
    assert error["loc"] == ["body", "confirm"]
    assert error["msg"].startswith("48 runs, 48,052,800 evaluations: about 35,")
    assert "send confirm: true" in error["msg"]
    assert client.get("/studies").json() == [] and run_count(sessions) == 0


def test_paper_study_preset_queues_48_runs(client: TestClient) -> None:
    study = client.post("/studies", json={"preset": "paper-study", "confirm": True}).json()
    assert study["runs"] == 48 and len(study["conditions"]) == 4
    assert study["conditions"][0]["max_evaluations"] == 12 * 1_002_000


def test_unknown_study_is_404(client: TestClient) -> None:
    assert client.get("/studies/99").status_code == 404
    assert client.post("/studies/99/cancel").status_code == 404
    assert client.get("/studies/0").status_code == 422


def test_progress_after_the_runs_are_driven(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    design = _design(factors={"learning_budget": [2, 1]})
    study = client.post("/studies", json={"design": design}).json()
    assert drive_all(sessions) == 4
    done = client.get(f"/studies/{study['id']}").json()
    assert done["status"] == "finished" and done["fraction_done"] == 1.0
    assert done["eta_seconds"] is None  # nothing left
    for condition in done["conditions"]:
        assert condition["finished"] == 2
        assert condition["evaluations"] == condition["max_evaluations"]
        assert all(run["best_so_far"] is not None for run in condition["runs"])
        assert all(run["generation"] == run["last_generation"] == 2 for run in condition["runs"])

    # the live curves: each condition's mean over its runs, the spread std or (wider) CI
    curves = client.get(f"/studies/{study['id']}/curves").json()
    ci = client.get(f"/studies/{study['id']}/curves", params={"band": "ci"}).json()
    assert [c["label"] for c in curves["conditions"]] == ["learning_budget=2", "learning_budget=1"]
    for condition, wide in zip(curves["conditions"], ci["conditions"], strict=True):
        gens = [client.get(f"/runs/{run}/generations").json() for run in condition["runs"]]
        best = condition["curves"]["best_so_far"]["generation"]
        assert best["x"] == [0.0, 1.0, 2.0]
        for g in range(3):
            values = [run[g]["best_so_far"] for run in gens]
            assert best["mean"][g] == pytest.approx(sum(values) / 2)
            half = abs(values[0] - values[1]) / 2  # the std of two values, x sqrt(2)
            assert best["high"][g] - best["mean"][g] == pytest.approx(half * 2**0.5)
            width = wide["curves"]["best_so_far"]["generation"]
            assert width["high"][g] - width["low"][g] >= best["high"][g] - best["low"][g]
        evals = condition["curves"]["diversity_paper"]["evaluations"]
        assert evals["x"][-1] == condition_max(done, condition["label"])
    (test,) = curves["tests"]
    assert test["at_generation"] == 2 and test["pairs"] == 2
    assert 0 <= test["p"] <= test["p_holm"] <= 1
    assert client.get(f"/studies/{study['id']}/curves", params={"band": "iqr"}).status_code == 422


def condition_max(study: dict[str, Any], label: str) -> float:
    """The evaluations a run of the condition ends at (every run of it alike)."""
    (condition,) = [c for c in study["conditions"] if c["label"] == label]
    return float(condition["runs"][0]["max_evaluations"])


def test_cancel_cancels_every_live_run(client: TestClient) -> None:
    study = client.post("/studies", json={"design": _design(seeds=[1])}).json()
    cancelled = client.post(f"/studies/{study['id']}/cancel")
    assert cancelled.status_code == 200
    body = cancelled.json()
    assert body["status"] == "ended"
    assert {run["status"] for c in body["conditions"] for run in c["runs"]} == {"cancelled"}
