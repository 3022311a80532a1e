"""``POST /runs`` refuses exactly what ``robofarm run`` refuses, naming the request field."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.coordinator.config import ConfigError, build_config
from tests.api.conftest import run_count

# (body, where the error points, words of the rule); each body holds one mistake.
REFUSED: list[tuple[dict[str, Any], list[Any], str]] = [
    (
        {"overrides": {"population_size": 1}},
        ["body", "overrides", "population_size"],
        "population_size: Input should be greater than or equal to 2",
    ),
    (
        {"overrides": {"mutation.sigma": 3}},
        ["body", "overrides", "mutation.sigma"],
        "mutation.sigma: Input should be less than or equal to 1",
    ),
    (
        {"overrides": {"mutation": {"sigma": -1}}},
        ["body", "overrides", "mutation", "sigma"],
        "mutation.sigma: Input should be greater than or equal to 0",
    ),
    (
        {"overrides": {"colour": "red"}},
        ["body", "overrides", "colour"],
        "colour: no such config key",
    ),
    (
        {"overrides": {"survivor_selection": "steady"}},
        ["body", "overrides", "survivor_selection"],
        "survivor_selection: Input should be 'elitist' or 'generational'",
    ),
    (
        {"overrides": {"mutation.p_add": 0.9}},
        ["body", "overrides"],
        "mutation: p_add + p_remove + p_toggle_phase must be 1",
    ),
    (
        {"preset": "paper", "overrides": {"max_evaluations": None}},
        ["body", "overrides"],
        "config: set max_evaluations or generations",
    ),
    (
        {"overrides": {"population_size": 12, "population_size.x": 1}},
        ["body", "overrides", "population_size.x"],
        "population_size.x: population_size is not a section",
    ),
    ({"seed": -1}, ["body", "seed"], "seed: Input should be greater than or equal to 0"),
    (
        {"seed": -1, "overrides": {"seed": 5}},  # the seed field is applied last, as --seed
        ["body", "seed"],
        "seed: Input should be greater than or equal to 0",
    ),
]


def _cli_message(body: dict[str, Any]) -> str:
    """What ``robofarm run --preset P --set k=v ... --seed S`` says about ``body``."""
    overrides = {**body.get("overrides", {})}
    if body.get("seed") is not None:
        overrides["seed"] = body["seed"]  # --seed after --set, as make_config does
    try:
        build_config(preset=body.get("preset", "quick"), overrides=overrides)
    except ConfigError as error:
        return str(error)
    return ""


@pytest.mark.parametrize(("body", "loc", "rule"), REFUSED, ids=lambda v: str(v)[:40])
def test_the_cli_refuses_these_too(body: dict[str, Any], loc: list[Any], rule: str) -> None:
    assert rule in _cli_message(body)


def test_a_bad_config_is_422_naming_the_field_and_writes_nothing(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    assert client.post("/runs", json={}).status_code == 201  # so "nothing" is not "empty"
    before = run_count(sessions)
    for body, loc, rule in REFUSED:
        response = client.post("/runs", json=body)
        assert response.status_code == 422, body
        [error] = response.json()["detail"]
        assert error["loc"] == loc, body
        assert rule in error["msg"], body
        assert error["msg"] in _cli_message(body).split("; "), body  # the CLI's very words
    assert run_count(sessions) == before


def test_several_mistakes_are_all_named_at_once(client: TestClient) -> None:
    body = {"overrides": {"population_size": 1, "duration": 0, "nope": 1}, "seed": -1}
    response = client.post("/runs", json=body)
    assert response.status_code == 422
    errors = response.json()["detail"]
    assert sorted(tuple(e["loc"]) for e in errors) == [
        ("body", "overrides", "duration"),
        ("body", "overrides", "nope"),
        ("body", "overrides", "population_size"),
        ("body", "seed"),
    ]
    assert {e["loc"][-1]: e["input"] for e in errors}["duration"] == 0


def test_request_fields_themselves_are_checked_by_fastapi(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    for body, loc in [
        ({"preset": "huge"}, ["body", "preset"]),
        ({"presett": "quick"}, ["body", "presett"]),
        ({"overrides": [1, 2]}, ["body", "overrides"]),
        ({"seed": "seven"}, ["body", "seed"]),
        ({"name": "x" * 201}, ["body", "name"]),
    ]:
        response = client.post("/runs", json=body)
        assert response.status_code == 422, body
        assert [e["loc"] for e in response.json()["detail"]] == [loc], body
    assert (
        client.post(
            "/runs", content=b"{not json", headers={"content-type": "application/json"}
        ).status_code
        == 422
    )
    assert run_count(sessions) == 0


def test_what_the_cli_accepts_the_api_stores_identically(client: TestClient) -> None:
    for body in [
        {},
        {"preset": "paper", "seed": 9, "name": "paper"},
        {"overrides": {"mutation.sigma": 0.2, "survivor_selection": "generational"}},
        {"overrides": {"mutation": {"p_add": 0.5, "p_remove": 0.4}}},
        {"overrides": {"max_evaluations": 5000, "generations": None}},
        {"seed": 2, "overrides": {"seed": -5}},  # the seed field replaces the override
    ]:
        response = client.post("/runs", json=body)
        assert response.status_code == 201, (body, response.text)
        assert _cli_message(body) == ""  # the CLI accepts it too
        overrides = {**body.get("overrides", {})}
        if "seed" in body:
            overrides["seed"] = body["seed"]
        expected = build_config(preset=str(body.get("preset", "quick")), overrides=overrides)
        assert response.json()["config"] == expected.model_dump(mode="json")
        assert response.json()["name"] == body.get("name")


def test_the_command_line_says_the_same_words(client: TestClient, sqlite_url: str) -> None:
    from tests.conftest import run_cli

    api = client.post("/runs", json={"overrides": {"mutation.sigma": 3}}).json()["detail"]
    cli = run_cli("run", "--queue-only", "--set", "mutation.sigma=3", "--db", sqlite_url)
    assert cli.returncode == 2
    assert cli.stderr.strip() == f"robofarm: error: {api[0]['msg']}"
