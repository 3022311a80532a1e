"""Runs: creation, snapshots, status, and the lease that keeps one coordinator per run."""

from __future__ import annotations

import dataclasses
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from multiprocessing.pool import Pool

import pytest

from robofarm import db
from tests.db.processes import race, wait_until

T0 = datetime(2026, 1, 1, 12, 0, tzinfo=UTC)


def test_create_get_list(sessions: db.SessionFactory) -> None:
    config = {"survivor_selection": "elitist", "population_size": 20, "mutation": {"sigma": 0.1}}
    with sessions() as session:
        first = db.create_run(session, config=config, seed=2**63 - 1, name="big seed")
        second = db.create_run(session, config={"x": (1, 2)}, seed=0, name=None)
        session.commit()
    with sessions() as session:
        row = db.get_run(session, first)
        assert db.get_run(session, 10**6) is None
        runs = db.list_runs(session)
        queued = db.list_runs(session, status="queued")
        running = db.list_runs(session, status="running")
    assert row is not None
    assert (row.config, row.seed, row.name, row.status) == (config, 2**63 - 1, "big seed", "queued")
    assert (row.generation, row.evaluations, row.lease_owner, row.error) == (-1, 0, None, None)
    assert row.created_at.tzinfo is not None and row.created_at.utcoffset() == timedelta(0)
    assert row.started_at is None and row.finished_at is None
    assert [r.id for r in runs] == [first, second] == [r.id for r in queued]
    assert runs[1].config == {"x": [1, 2]}
    assert running == []
    with pytest.raises(dataclasses.FrozenInstanceError):
        row.status = "running"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"config": [1], "seed": 1, "name": None}, "config: expected a JSON object"),
        ({"config": {"f": float("nan")}, "seed": 1, "name": None}, "config: not JSON"),
        ({"config": {"o": object()}, "seed": 1, "name": None}, "config: not JSON"),
        ({"config": {}, "seed": 2**63, "name": None}, "seed: .* 64-bit"),
        ({"config": {}, "seed": 1.5, "name": None}, "seed: expected an integer"),
        ({"config": {}, "seed": True, "name": None}, "seed: expected an integer"),
        ({"config": {}, "seed": 1, "name": "n" * 201}, "name: at most 200"),
    ],
)
def test_create_run_rejects_bad_arguments(
    sessions: db.SessionFactory, kwargs: dict[str, object], message: str
) -> None:
    with sessions() as session, pytest.raises(ValueError, match=message):
        db.create_run(session, **kwargs)  # type: ignore[arg-type]


def test_claim_renew_release(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    run_id = make_run()
    with sessions() as session:
        assert db.claim_run(session, run_id, "a", 60, now=T0)
        session.commit()
        row = db.get_run(session, run_id)
        assert row is not None
        assert (row.status, row.lease_owner) == ("running", "a")
        assert row.started_at == T0 and row.lease_expires_at == T0 + timedelta(seconds=60)
        # Held by a: b cannot claim or renew; a can re-claim and renew.
        assert not db.claim_run(session, run_id, "b", 60, now=T0 + timedelta(seconds=59))
        assert not db.renew_lease(session, run_id, "b", 60, now=T0)
        assert db.claim_run(session, run_id, "a", 60, now=T0 + timedelta(seconds=30))
        assert db.renew_lease(session, run_id, "a", 120, now=T0 + timedelta(seconds=40))
        session.commit()
        row = db.get_run(session, run_id)
        assert row is not None
        assert row.lease_expires_at == T0 + timedelta(seconds=160)
        assert row.started_at == T0  # kept from the first claim
        # Expired: b takes over, a's renewal now fails.
        assert db.claim_run(session, run_id, "b", 60, now=T0 + timedelta(seconds=161))
        assert not db.renew_lease(session, run_id, "a", 60, now=T0 + timedelta(seconds=162))
        assert not db.release_lease(session, run_id, "a")
        assert db.release_lease(session, run_id, "b")
        session.commit()
        row = db.get_run(session, run_id)
        assert row is not None
        assert (row.status, row.lease_owner, row.lease_expires_at) == ("running", None, None)
        # Released: anyone may claim at once.
        assert db.claim_run(session, run_id, "c", 60, now=T0 + timedelta(seconds=163))
        session.commit()


def test_expired_lease_can_still_be_renewed_by_its_owner(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        assert db.claim_run(session, run_id, "a", 1, now=T0)
        assert db.renew_lease(session, run_id, "a", 1, now=T0 + timedelta(hours=1))
        session.commit()


def test_claim_refuses_missing_and_terminal_runs(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    with sessions() as session:
        assert not db.claim_run(session, 10**6, "a", 60)
    for status in db.TERMINAL_RUN_STATUSES:
        run_id = make_run()
        with sessions() as session:
            assert db.claim_run(session, run_id, "a", 60)
            db.set_run_status(session, run_id, status, error="boom" if status == "failed" else None)
            session.commit()
            row = db.get_run(session, run_id)
            assert row is not None
            assert row.status == status and row.finished_at is not None
            assert row.lease_owner is None  # terminal states drop the lease
            assert not db.claim_run(session, run_id, "a", 60)
            assert not db.renew_lease(session, run_id, "a", 60)
    with sessions() as session:
        failed = db.list_runs(session, status="failed")
    assert [r.error for r in failed] == ["boom"]


def test_requeue_clears_finished_at(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        db.set_run_status(session, run_id, "failed", error="worker lost")
        db.set_run_status(session, run_id, "queued")
        session.commit()
        row = db.get_run(session, run_id)
    assert row is not None
    assert (row.status, row.finished_at, row.error) == ("queued", None, None)


def test_lease_argument_errors(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    run_id = make_run()
    with sessions() as session:
        with pytest.raises(ValueError, match="owner: must not be empty"):
            db.claim_run(session, run_id, "", 60)
        with pytest.raises(ValueError, match="ttl_seconds: must be > 0"):
            db.claim_run(session, run_id, "a", 0)
        with pytest.raises(ValueError, match="ttl_seconds: must be finite"):
            db.renew_lease(session, run_id, "a", float("inf"))
        with pytest.raises(ValueError, match="now: expected an aware datetime"):
            db.claim_run(session, run_id, "a", 1, now=datetime(2026, 1, 1))
        with pytest.raises(ValueError, match="status: expected one of"):
            db.set_run_status(session, run_id, "done")
        with pytest.raises(ValueError, match="status: expected one of"):
            db.list_runs(session, status="paused")
        with pytest.raises(db.NotFoundError, match="run_id: no run"):
            db.set_run_status(session, 10**6, "finished")


def test_claimable_runs(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    queued, held, expired, finished = (make_run() for _ in range(4))
    with sessions() as session:
        assert db.claim_run(session, held, "a", 60, now=T0)
        assert db.claim_run(session, expired, "a", 10, now=T0)
        db.set_run_status(session, finished, "finished")
        session.commit()
        ids = [r.id for r in db.claimable_runs(session, now=T0 + timedelta(seconds=30))]
    assert ids == [queued, expired]


def _race_threads(sessions: db.SessionFactory, run_id: int, owners: list[str]) -> list[str]:
    """Every owner claims ``run_id`` at the same moment; returns the winners."""
    barrier = threading.Barrier(len(owners))

    def contend(owner: str) -> bool:
        with sessions() as session:
            barrier.wait()
            won = db.claim_run(session, run_id, owner, 60)
            session.commit()
        return won

    with ThreadPoolExecutor(len(owners)) as pool:
        futures = {owner: pool.submit(contend, owner) for owner in owners}
        return [owner for owner, future in futures.items() if future.result()]


def test_claim_race_between_threads_has_one_winner(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    for _ in range(8):
        run_id = make_run()
        winners = _race_threads(sessions, run_id, [f"coordinator-{i}" for i in range(4)])
        assert len(winners) == 1
        with sessions() as session:
            row = db.get_run(session, run_id)
        assert row is not None and row.lease_owner == winners[0]


def _claim_at(url: str, run_ids: list[int], start_at: float) -> list[int]:
    owner = f"process-{os.getpid()}"
    engine = db.make_engine(url)
    sessions = db.session_factory(engine)
    won = []
    wait_until(start_at)
    for run_id in run_ids:
        with sessions() as session:
            if db.claim_run(session, run_id, owner, 60):
                won.append(run_id)
            session.commit()
    engine.dispose()
    return won


def test_claim_race_between_processes_has_one_winner(
    spawn_pool: Pool, db_url: str, make_run: Callable[..., int]
) -> None:
    run_ids = [make_run() for _ in range(20)]
    results = race(spawn_pool, _claim_at, db_url, run_ids)
    won = sorted(run_id for result in results for run_id in result)
    assert won == run_ids  # every run claimed, none twice


def test_cancel_run_never_overwrites_a_run_that_has_ended(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    running, finished = make_run(), make_run()
    with sessions() as session:
        assert db.claim_run(session, running, "a", 60, now=T0)
        db.set_run_status(session, finished, "finished")
        session.commit()
        assert db.cancel_run(session, running) is None
        assert db.cancel_run(session, finished) == "finished"
        assert db.cancel_run(session, running) == "cancelled"
        session.commit()
        run, done = db.get_run(session, running), db.get_run(session, finished)
        assert run is not None and done is not None
        assert (run.status, run.lease_owner, run.finished_at is not None) == (
            "cancelled",
            None,
            True,
        )
        assert done.status == "finished"
        # Its coordinator learns at the next renewal.
        assert not db.renew_lease(session, running, "a", 60)
        with pytest.raises(db.NotFoundError, match="run_id: no run"):
            db.cancel_run(session, 10**6)
