"""An API client over each database (SQLite file, fresh PostgreSQL database), the same
database's sessions for checking what the API says against ``db``, and run helpers."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.api import create_app
from robofarm.coordinator.driving import serve_runs
from tests.conftest import TINY


@pytest.fixture
def client(database_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(database_url=database_url)) as test_client:
        yield test_client


@pytest.fixture
def sessions(client: TestClient, database_url: str) -> Iterator[db.SessionFactory]:
    """Sessions of their own (the client's app migrated the database already)."""
    engine = db.make_engine(database_url)
    yield db.session_factory(engine)
    engine.dispose()


def launch(client: TestClient, **overrides: Any) -> dict[str, Any]:
    """POST a TINY run (4 robots, 2 generations of 1-s trials) and return its body."""
    response = client.post(
        "/runs", json={"preset": "quick", "overrides": {**TINY, **overrides}, "seed": 3}
    )
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def drive_all(sessions: db.SessionFactory) -> int:
    """Drive every queued run to its end with the real coordinator, in this process."""
    return serve_runs(
        sessions, local=True, ray_address=None, poll_seconds=0.1, once=True, log=lambda _: None
    )


def run_count(sessions: db.SessionFactory) -> int:
    with sessions() as session:
        return len(db.list_runs(session))


def series_drawn(svg: str) -> set[str]:
    """The series a chart of the API draws: the ids of its groups that hold a line or a
    marker (matplotlib writes an empty group for a series without a point)."""
    return set(re.findall(r'<g id="([\w-]+)">\s*<path', svg)) - {"patch_1", "figure_1"}
