"""``api.cache``: a finished run's answers kept in memory, as ``robofarm serve`` runs it.

What is answered from the cache is byte for byte what the routes answer; only finished
runs no coordinator holds are kept; a deleted run is a 404 at once, a changed run row
drops its answers; ``If-None-Match`` gets a 304; reads needing the token still need it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from robofarm import db
from robofarm.api import cache, create_app
from tests.api.conftest import drive_all, launch

TOKEN = "cache-test-token"


@pytest.fixture(autouse=True)
def _no_live_window(monkeypatch: pytest.MonkeyPatch) -> None:
    """A run seen live is looked up again at once (not after a second): the tests finish
    runs faster than that."""
    monkeypatch.setattr(cache, "LIVE_RECHECK_SECONDS", 0.0)


@pytest.fixture
def cached(database_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(database_url=database_url, cache_finished=True)) as client:
        yield client


def _paths(run_id: int) -> list[str]:
    return [
        f"/runs/{run_id}",
        f"/runs/{run_id}/generations",
        f"/runs/{run_id}/best?limit=3",
        f"/runs/{run_id}/robots?limit=2&offset=1",
        f"/runs/{run_id}/robots/0",
        f"/runs/{run_id}/robots/1/samples",
    ]


def test_a_finished_runs_answers_are_the_routes_own_and_revalidate(
    cached: TestClient, client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id = launch(cached)["id"]
    queued = cached.get(f"/runs/{run_id}")
    assert queued.status_code == 200 and "etag" not in queued.headers  # not finished: not kept
    drive_all(sessions)
    for path in _paths(run_id):
        first, again, plain = cached.get(path), cached.get(path), client.get(path)
        assert first.status_code == again.status_code == plain.status_code == 200, path
        assert first.content == again.content == plain.content, path
        etag = again.headers["etag"]
        assert first.headers["etag"] == etag and "etag" not in plain.headers
        assert again.headers["content-type"] == plain.headers["content-type"]
        not_modified = cached.get(path, headers={"If-None-Match": etag})
        assert not_modified.status_code == 304 and not_modified.content == b""
        assert cached.get(path, headers={"If-None-Match": '"other"'}).status_code == 200

    # Anything that writes the run's row (here its name) is a new version: answered afresh.
    with sessions() as session:
        session.execute(update(db.Run).where(db.Run.id == run_id).values(name="renamed"))
        session.commit()
    renamed = cached.get(f"/runs/{run_id}")
    assert renamed.json()["name"] == "renamed" and renamed.headers["etag"] != etag
    assert cached.get(f"/runs/{run_id}", headers={"If-None-Match": etag}).status_code == 200

    # Bad query values are the routes' 422, whether or not the run is cached.
    assert cached.get(f"/runs/{run_id}/best?limit=0").status_code == 422
    assert cached.get(f"/runs/{run_id}/robots/999").status_code == 404

    with sessions() as session:
        assert db.delete_run(session, run_id)
        session.commit()
    for path in _paths(run_id):
        assert cached.get(path).status_code == 404, path


def test_reads_that_need_the_token_still_need_it(database_url: str) -> None:
    app = create_app(
        database_url=database_url, cache_finished=True, api_token=TOKEN, auth_reads=True
    )
    good = {"Authorization": f"Bearer {TOKEN}"}
    with TestClient(app) as client:
        run_id = launch_with(client, good)
        engine = db.make_engine(database_url)
        try:
            drive_all(db.session_factory(engine))
        finally:
            engine.dispose()
        path = f"/runs/{run_id}/generations"
        assert client.get(path, headers=good).status_code == 200
        assert client.get(path, headers=good).headers["etag"]  # now kept
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": TOKEN}):
            assert client.get(path, headers=headers).status_code == 401


def launch_with(client: TestClient, headers: dict[str, str]) -> int:
    from tests.conftest import TINY

    response = client.post(
        "/runs", json={"preset": "quick", "overrides": TINY, "seed": 3}, headers=headers
    )
    assert response.status_code == 201, response.text
    run_id: int = response.json()["id"]
    return run_id


def test_identical_reads_share_a_computation_that_started_after_them() -> None:
    flight: cache._SingleFlight[str, int] = cache._SingleFlight()
    started: list[int] = []
    release = asyncio.Event()

    async def compute() -> int:
        started.append(len(started))
        await release.wait()
        return len(started)

    async def main() -> list[int]:
        first = [asyncio.ensure_future(flight.get("k", compute)) for _ in range(3)]
        await asyncio.sleep(0)  # the computation starts: the three share it
        later = [asyncio.ensure_future(flight.get("k", compute)) for _ in range(2)]
        await asyncio.sleep(0)
        release.set()  # the two that came during it wait for the next one
        return list(await asyncio.gather(*first, *later))

    assert asyncio.run(main()) == [1, 1, 1, 2, 2]
    assert started == [0, 1]
