"""Inputs a hostile or careless client sends: each refused with a 422 or 413 naming the
field, none a 500, and no large input echoed back."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.api import create_app
from robofarm.api.settings import ApiSettings
from tests.api.conftest import run_count

JSON = {"content-type": "application/json"}


@pytest.mark.parametrize(
    ("body", "loc", "kind"),
    [
        ('{"seed": NaN}', ["body", "seed"], "finite_number"),
        ('{"seed": Infinity}', ["body", "seed"], "finite_number"),
        (
            '{"overrides": {"duration": -Infinity}}',
            ["body", "overrides", "duration"],
            "finite_number",
        ),
        (
            '{"overrides": {"mutation.sigma": 1e400}}',
            ["body", "overrides", "mutation.sigma"],
            "finite_number",
        ),
        ('{"name": "\\ud800"}', ["body", "name"], "string_unicode"),
        ('{"name": "a\\u0000b"}', ["body", "name"], "string_nul"),
        ('{"overrides": {"a\\u0000": 1}}', ["body", "overrides", "a\x00"], "string_nul"),
        ('{"overrides": {"x": ["\\udfff"]}}', ["body", "overrides", "x", 0], "string_unicode"),
        ('{"seed": false}', ["body", "seed"], "int_type"),
        (
            '{"overrides": {"population_size": true}}',
            ["body", "overrides", "population_size"],
            "value_error",
        ),
        ('{"seed": 1' + "0" * 4400 + "}", ["body"], "int_parsing_size"),
        ("[" * 100_000 + "]" * 100_000, ["body"], "json_invalid"),
        ('{"overrides": {"x": ' + "[" * 100 + "]" * 100 + "}}", None, "json_invalid"),
        (b"\xff\xfe", ["body"], "json_invalid"),
    ],
)
def test_bad_json_is_a_422_naming_the_field(
    client: TestClient, sessions: object, body: str | bytes, loc: list[object] | None, kind: str
) -> None:
    response = client.post("/runs", content=body, headers=JSON)
    assert response.status_code == 422, response.text
    (error,) = response.json()["detail"]
    assert error["type"] == kind
    if loc is not None:
        assert error["loc"] == loc
    assert len(response.content) < 1_000  # the input is not echoed back whole


def test_nothing_bad_is_written(client: TestClient, sessions: db.SessionFactory) -> None:
    for body in ('{"name": "a\\u0000"}', '{"seed": NaN}', '{"seed": true}'):
        assert client.post("/runs", content=body, headers=JSON).status_code == 422
    assert run_count(sessions) == 0


def test_bodies_over_the_limit_are_a_413(sqlite_url: str) -> None:
    settings = ApiSettings(max_body_bytes=1_000)
    with TestClient(create_app(database_url=sqlite_url, settings=settings)) as client:
        big = b'{"name": "' + b"x" * 2_000 + b'"}'
        declared = client.post("/runs", content=big, headers=JSON)
        assert declared.status_code == 413
        assert "1,000 bytes" in declared.json()["detail"][0]["msg"]

        def stream() -> Iterator[bytes]:
            yield b'{"name": "'
            for _ in range(100):
                yield b"x" * 100
            yield b'"}'

        streamed = client.post("/runs", content=stream(), headers=JSON)  # chunked, no length
        assert streamed.status_code == 413
        assert client.post("/runs", content=b'{"name": "ok"}', headers=JSON).status_code == 201


def test_the_default_limit_is_one_mebibyte_and_a_long_422_is_not_echoed(client: TestClient) -> None:
    body = b'{"name": "' + b"x" * ((1 << 20) + 1) + b'"}'
    assert client.post("/runs", content=body, headers=JSON).status_code == 413
    long_name = client.post("/runs", json={"name": "x" * 500_000})
    assert long_name.status_code == 422
    assert long_name.json()["detail"][0]["loc"] == ["body", "name"]
    assert len(long_name.content) < 1_000
    short = client.post("/runs", json={"seed": "seven"})
    assert short.json()["detail"][0]["input"] == "seven"  # small inputs are still shown
