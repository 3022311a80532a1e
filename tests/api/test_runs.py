"""``/runs`` against a real coordinator: what the API reports is what the database holds."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from datetime import datetime
from typing import Any, get_args

from fastapi.testclient import TestClient
from sqlalchemy import update

from robofarm import db, robot
from robofarm.api.schemas import RunStatus
from robofarm.coordinator.config import RunConfig, build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.errors import RunCancelled
from robofarm.coordinator.runner import Coordinator
from robofarm.worker import evaluate_genome, get_preset
from robofarm.worker.task import TaskRequest, TaskResult
from tests.api.conftest import drive_all, launch
from tests.conftest import TINY


def _wait_for(
    fetch: Callable[[], dict[str, Any]], ready: Callable[[dict[str, Any]], bool], timeout: float
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        body = fetch()
        if ready(body):
            return body
        if time.monotonic() > deadline:
            raise AssertionError(f"not reached in {timeout} s; last answer: {body}")
        time.sleep(0.05)


def test_status_type_lists_the_databases_statuses() -> None:
    assert get_args(RunStatus) == db.RUN_STATUSES


def test_a_launched_run_is_queued_with_the_config_the_cli_would_build(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    body = launch(client, population_size=6)
    expected = build_config(preset="quick", overrides={**TINY, "population_size": 6, "seed": 3})
    assert body["status"] == "queued" and body["generation"] == -1 and body["seed"] == 3
    assert body["config"] == expected.model_dump(mode="json")
    with sessions() as session:
        row = db.get_run(session, body["id"])
    assert row is not None and row.config == body["config"] and row.status == "queued"
    assert datetime.fromisoformat(body["created_at"]) == row.created_at

    named = client.post("/runs", json={"preset": "paper", "name": "paper run"}).json()
    listed = client.get("/runs").json()
    assert [r["id"] for r in listed] == [body["id"], named["id"]]
    assert listed[1]["name"] == "paper run" and listed[1]["seed"] == 0
    assert set(listed[0]) == {
        "id",
        "name",
        "status",
        "seed",
        "generation",
        "evaluations",
        "created_at",
        "started_at",
        "finished_at",
        "study_id",
        "condition",
    }
    assert (listed[0]["study_id"], listed[0]["condition"]) == (None, None)  # no study
    assert len(client.get("/runs", params={"status": "queued"}).json()) == 2
    assert client.get("/runs", params={"status": "finished"}).json() == []


def test_progress_curves_and_best_robots_of_a_finished_run_are_the_databases(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id = launch(client)["id"]
    assert drive_all(sessions) == 1
    config = RunConfig.model_validate(client.get(f"/runs/{run_id}").json()["config"])
    with sessions() as session:
        run = db.get_run(session, run_id)
        stats = db.generation_stats(session, run_id)
        best_rows = db.best_robots(session, run_id, limit=3)
        counts = db.run_progress(session, run_id)
    assert run is not None and run.status == "finished"

    progress = client.get(f"/runs/{run_id}").json()
    assert progress["status"] == "finished" and progress["coordinator"] is None
    assert progress["generation"] == run.generation == config.last_generation == 2
    assert progress["current_generation"] == counts["current_generation"] == 2
    assert progress["evaluations"] == run.evaluations == progress["live_evaluations"]
    assert progress["max_evaluations"] == config.evaluations_after(2) == run.evaluations
    assert progress["fraction_done"] == 1.0
    assert progress["best_so_far"] == stats[-1].best_so_far
    assert progress["diversity"] == stats[-1].diversity and progress["diversity_generation"] == 2
    assert progress["diversity_paper"] == stats[-1].diversity_paper is not None
    assert progress["robots_done"] == progress["robots_total"] == counts["robots"]["total"] == 4
    assert progress["robots_failed"] == counts["robots"]["failed"] == 0
    assert datetime.fromisoformat(progress["finished_at"]) == run.finished_at

    generations = client.get(f"/runs/{run_id}/generations").json()
    assert [g["generation"] for g in generations] == list(range(config.last_generation + 1))
    assert [g["evaluations"] for g in generations] == [
        config.evaluations_after(g) for g in (0, 1, 2)
    ]
    # every generation complete, with both measures
    assert all(g["diversity"] is not None for g in generations)
    assert all(g["diversity_paper"] is not None for g in generations)
    fields = ("best", "mean", "std", "best_so_far", "diversity", "diversity_paper", "wall_seconds")
    for answer, row in zip(generations, stats, strict=True):
        for field in fields:
            assert answer[field] == getattr(row, field), field
        assert datetime.fromisoformat(answer["created_at"]) == row.created_at

    best = client.get(f"/runs/{run_id}/best", params={"limit": 3}).json()
    assert [r["robot_id"] for r in best] == [r.robot_id for r in best_rows]
    assert [r["fitness"] for r in best] == [r.fitness for r in best_rows]
    assert best[0]["fitness"] == progress["best_so_far"]
    for answer, row in zip(best, best_rows, strict=True):
        assert answer["genome"]["format"] == "robofarm.genome/1"
        assert robot.loads(json.dumps(answer["genome"])) == robot.loads(row.genome)
        assert answer["learned_params"] == list(row.learned_params or ())
        assert answer["status"] == "done" and answer["evaluations"] == config.learning_budget
        # The learned genome is the robot as measured: it gives its fitness back, bit for bit.
        learned = robot.loads(json.dumps(answer["learned_genome"]))
        assert list(robot.parameters(learned)) == answer["learned_params"]
        physics = get_preset(config.physics).with_duration(config.duration)
        assert evaluate_genome(learned, physics).fitness == answer["fitness"]
    assert len(client.get(f"/runs/{run_id}/best").json()) == 10  # 12 robots, default 10

    # A generation recorded before the paper's measure was stored (revision 0002) has the
    # zss measure only: the API says so with a null instead of hiding the generation.
    with sessions() as session:
        session.execute(
            update(db.GenerationStat)
            .where(db.GenerationStat.run_id == run_id, db.GenerationStat.generation == 2)
            .values(diversity_paper=None)
        )
        session.commit()
    progress = client.get(f"/runs/{run_id}").json()
    assert progress["diversity"] == stats[-1].diversity and progress["diversity_paper"] is None
    after = client.get(f"/runs/{run_id}/generations").json()
    assert [g["diversity_paper"] is None for g in after] == [False, False, True]


class _Stalls:
    """Evaluates the first ``results`` robots for real, then stalls as a busy farm would,
    until the coordinator tells it to stop (its lease gone: the run was cancelled)."""

    def __init__(self, results: int) -> None:
        self._local = LocalDispatcher()
        self._left = results

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for request in requests:
            if self._left == 0:
                assert stop is not None and stop.wait(30), "the coordinator never said stop"
                return
            self._left -= 1
            yield from self._local.run([request])

    def close(self) -> None:
        return None


def test_progress_mid_generation_then_cancel_stops_the_coordinator(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id = launch(client, generations=3)["id"]
    config = RunConfig.model_validate(client.get(f"/runs/{run_id}").json()["config"])
    coordinator = Coordinator(sessions=sessions, dispatcher=_Stalls(4 + 2), lease_ttl=0.6)
    outcome: list[BaseException] = []

    def drive() -> None:
        try:
            coordinator.run(run_id)
        except RunCancelled as error:
            outcome.append(error)

    thread = threading.Thread(target=drive, daemon=True)
    thread.start()
    progress = _wait_for(
        lambda: client.get(f"/runs/{run_id}").json(),
        lambda p: (
            p["current_generation"] == 1
            and p["robots_done"] == 2
            and p["diversity_generation"] == 0
        ),
        timeout=60,
    )
    with sessions() as session:
        gen0 = db.generation_stats(session, run_id)[0]
        back = [r for r in db.robots_of_generation(session, run_id, 1) if r.status != "pending"]
    assert progress["status"] == "running" and progress["coordinator"] == coordinator.owner
    assert progress["generation"] == 0 and progress["evaluations"] == config.evaluations_after(0)
    assert progress["live_evaluations"] == config.evaluations_after(0) + 2 * config.learning_budget
    assert progress["max_evaluations"] == config.evaluations_after(3)
    assert progress["fraction_done"] == progress["live_evaluations"] / progress["max_evaluations"]
    assert progress["robots_total"] == config.offspring_size and len(back) == 2
    fitness = [gen0.best_so_far, *(r.fitness for r in back if r.fitness is not None)]
    assert progress["best_so_far"] == max(fitness)
    assert progress["diversity"] == gen0.diversity
    assert progress["diversity_paper"] == gen0.diversity_paper

    cancelled = client.post(f"/runs/{run_id}/cancel")
    assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
    thread.join(15)
    assert not thread.is_alive() and len(outcome) == 1  # the coordinator stopped: RunCancelled
    after = client.get(f"/runs/{run_id}").json()
    assert after["status"] == "cancelled" and after["coordinator"] is None
    assert after["robots_done"] == 2  # what came back before the cancel is kept
    again = client.post(f"/runs/{run_id}/cancel")
    assert again.status_code == 409
    assert again.json() == {"detail": f"run {run_id}: is already cancelled"}


def test_cancel_a_queued_run_as_the_cli_does_and_refuse_an_ended_one(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    queued, finished = launch(client)["id"], launch(client)["id"]
    response = client.post(f"/runs/{queued}/cancel")
    assert response.status_code == 200
    assert response.json()["status"] == "cancelled" and response.json()["finished_at"]
    with sessions() as session:
        row = db.get_run(session, queued)
    assert row is not None and row.status == "cancelled" and row.lease_owner is None
    assert drive_all(sessions) == 1  # only the other one: a cancelled run is never claimed
    for run_id, status in ((queued, "cancelled"), (finished, "finished")):
        refused = client.post(f"/runs/{run_id}/cancel")
        assert refused.status_code == 409
        assert refused.json() == {"detail": f"run {run_id}: is already {status}"}
    assert client.get(f"/runs/{finished}").json()["status"] == "finished"


def test_an_unknown_run_is_404_naming_it(client: TestClient) -> None:
    for method, url in [
        ("GET", "/runs/987"),
        ("GET", "/runs/987/generations"),
        ("GET", "/runs/987/best"),
        ("POST", "/runs/987/cancel"),
    ]:
        response = client.request(method, url)
        assert response.status_code == 404, url
        assert response.json() == {"detail": "run 987: no such run"}, url


def test_bad_ids_and_queries_are_422_naming_them(client: TestClient) -> None:
    for method, url, loc in [
        ("GET", "/runs/0", ["path", "run_id"]),
        ("GET", "/runs/-4", ["path", "run_id"]),
        ("GET", "/runs/abc", ["path", "run_id"]),
        ("GET", "/runs/2147483648/generations", ["path", "run_id"]),  # beyond the id column
        ("POST", "/runs/0/cancel", ["path", "run_id"]),
        ("GET", "/runs/1/best?limit=0", ["query", "limit"]),
        ("GET", "/runs/1/best?limit=1001", ["query", "limit"]),
        ("GET", "/runs/1/best?limit=many", ["query", "limit"]),
        ("GET", "/runs?status=done", ["query", "status"]),
    ]:
        response = client.request(method, url)
        assert response.status_code == 422, url
        assert [e["loc"] for e in response.json()["detail"]] == [loc], url


def test_runs_come_a_page_at_a_time_with_the_total(client: TestClient) -> None:
    ids = [launch(client, population_size=4)["id"] for _ in range(3)]
    everything = client.get("/runs")
    assert [r["id"] for r in everything.json()] == ids
    assert everything.headers["x-total-count"] == "3"
    page = client.get("/runs", params={"limit": 2, "offset": 1})
    assert [r["id"] for r in page.json()] == ids[1:]
    assert page.headers["x-total-count"] == "3"
    assert client.get("/runs", params={"offset": 3}).json() == []
    for bad in ({"limit": 0}, {"limit": 1001}, {"offset": -1}):
        assert client.get("/runs", params=bad).status_code == 422, bad
    schema = client.get("/openapi.json").json()["paths"]["/runs"]["get"]
    limit = next(p for p in schema["parameters"] if p["name"] == "limit")
    assert limit["schema"]["maximum"] == 1000 and limit["schema"]["default"] == 100
    assert "X-Total-Count" in schema["responses"]["200"]["headers"]
