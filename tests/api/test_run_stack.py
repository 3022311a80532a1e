"""``GET /runs/{id}`` says what software simulates the run: its recorded ``stack``, the
``fingerprint`` (``unknown`` for a run recorded without one) and the ``waiting`` note."""

from __future__ import annotations

from fastapi.testclient import TestClient

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.worker import stack
from tests.api.conftest import launch
from tests.conftest import TINY

WAITING = "no node of the farm has physics 0123456789abcdef (mujoco 4.0.1)"


def _create(sessions: db.SessionFactory, *, with_stack: bool) -> int:
    config = build_config(preset="quick", overrides={**TINY, "seed": 2}).model_dump(mode="json")
    recorded = stack.current(native_filter=False).as_dict() if with_stack else None
    with sessions() as session:
        run_id = db.create_run(session, config=config, seed=2, stack=recorded)
        session.commit()
    return run_id


def test_a_run_with_a_stack_shows_it_its_fingerprint_and_why_it_waits(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id = _create(sessions, with_stack=True)
    recorded = stack.current(native_filter=False).as_dict()
    body = client.get(f"/runs/{run_id}").json()
    assert body["stack"] == recorded
    assert body["fingerprint"] == recorded["fingerprint"] != stack.UNKNOWN
    assert body["waiting"] is None

    with sessions() as session:
        db.set_run_waiting(session, run_id, WAITING)
        session.commit()
    assert client.get(f"/runs/{run_id}").json()["waiting"] == WAITING
    with sessions() as session:
        db.set_run_waiting(session, run_id, None)
        session.commit()
    assert client.get(f"/runs/{run_id}").json()["waiting"] is None


def test_a_run_without_a_stack_is_unknown(client: TestClient, sessions: db.SessionFactory) -> None:
    run_id = _create(sessions, with_stack=False)
    body = client.get(f"/runs/{run_id}").json()
    assert (body["stack"], body["fingerprint"], body["waiting"]) == (None, "unknown", None)


def test_the_launched_runs_detail_carries_the_fields_and_the_schema_documents_them(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    body = launch(client)
    with sessions() as session:
        row = db.get_run(session, body["id"])
    assert row is not None
    assert body["stack"] == row.stack
    assert body["fingerprint"] == (row.fingerprint or "unknown")
    assert body["waiting"] is None
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for name in ("RunDetail", "RunProgress"):
        properties = schemas[name]["properties"]
        assert {"stack", "fingerprint", "waiting"} <= set(properties), name
        assert "unknown" in properties["fingerprint"]["description"]
