"""The server's limits: runs per client per minute, the limits on a run, written into the
OpenAPI description."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from robofarm.api import create_app
from robofarm.api.ratelimit import RateLimited, RateLimiter
from robofarm.api.settings import ApiSettings
from robofarm.coordinator.limits import Limits
from tests.conftest import TINY


def test_the_limiter_counts_a_sliding_minute_per_client() -> None:
    now = [0.0]
    limiter = RateLimiter(per_minute=2, clock=lambda: now[0])
    limiter.hit("a")
    limiter.hit("a")
    limiter.hit("b")
    with pytest.raises(RateLimited) as caught:
        limiter.hit("a")
    assert caught.value.retry_after == 60
    now[0] = 60.5
    limiter.hit("a")
    with pytest.raises(ValueError, match="per_minute"):
        RateLimiter(per_minute=0)


def test_a_client_over_its_runs_per_minute_gets_429(sqlite_url: str) -> None:
    settings = ApiSettings(runs_per_minute=2, limits=Limits(max_population=8))
    with TestClient(create_app(database_url=sqlite_url, settings=settings)) as client:
        body = {"overrides": TINY}
        assert [client.post("/runs", json=body).status_code for _ in range(3)] == [201, 201, 429]
        refused = client.post("/runs", json=body)
        assert refused.status_code == 429 and int(refused.headers["retry-after"]) >= 1
        too_big = client.post("/runs", json={"overrides": {**TINY, "population_size": 9}})
        assert too_big.status_code == 422
        assert too_big.json()["detail"][0]["loc"] == ["body", "overrides", "population_size"]
        description = client.get("/openapi.json").json()["info"]["description"]
    assert "At most 2 runs queued per client address per minute" in description
    assert "population_size and offspring_size at most 8" in description
    assert "ROBOFARM_MAX_EVALUATIONS" in description and "1,048,576 bytes" in description


def test_settings_from_the_environment() -> None:
    assert ApiSettings.from_env({}) == ApiSettings()
    assert ApiSettings.from_env({"ROBOFARM_MAX_BODY_BYTES": "100"}).max_body_bytes == 100
    with pytest.raises(ValueError, match="ROBOFARM_MAX_RUNS_PER_MINUTE='0': must be >= 1"):
        ApiSettings.from_env({"ROBOFARM_MAX_RUNS_PER_MINUTE": "0"})


def test_no_page_loads_scripts_from_a_cdn(client: TestClient) -> None:
    """The dashboard and the docs pages (Swagger UI, ReDoc) name no other host: their
    files come from this server (tests/api/test_page.py loads them in Chromium)."""
    for path in ("/", "/docs", "/redoc"):
        page = client.get(path)
        assert page.status_code == 200, path
        assert "://" not in page.text and "cdn." not in page.text, path
        assert "default-src 'none'" in page.headers["content-security-policy"], path
    assert client.get("/openapi.json").status_code == 200
    redoc = client.get("/docs/static/redoc.standalone.js")  # served without its CDN logo
    assert redoc.status_code == 200 and b"cdn.redoc.ly" not in redoc.content
