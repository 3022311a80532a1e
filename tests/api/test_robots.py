"""``/runs/{id}/robots``: every robot of a finished run, checked against the database rows
(a lineage walked by hand through ``parent_id``, the population and samples tables) and
its MJCF loaded in MuJoCo."""

from __future__ import annotations

import json
from typing import Any, get_args

import mujoco
import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import select

from robofarm import db, robot
from robofarm.api.schemas import RobotStatus
from robofarm.coordinator.config import RunConfig
from robofarm.worker.model import mjcf
from robofarm.worker.presets import get_preset
from tests.api.conftest import drive_all, launch


def _finished_run(client: TestClient, sessions: db.SessionFactory) -> tuple[int, RunConfig]:
    """A TINY run of three generations after the initial one (16 robots), driven to its end."""
    run_id = launch(client, generations=3)["id"]
    assert drive_all(sessions) == 1
    config = RunConfig.model_validate(client.get(f"/runs/{run_id}").json()["config"])
    return run_id, config


def _all_rows(sessions: db.SessionFactory, run_id: int) -> dict[int, db.RobotRow]:
    with sessions() as session:
        ids = session.execute(
            select(db.Robot.robot_id).where(db.Robot.run_id == run_id).order_by(db.Robot.robot_id)
        ).scalars()
        rows = {i: db.get_robot(session, run_id, i) for i in ids}
    return {i: row for i, row in rows.items() if row is not None}


def test_robot_status_type_lists_the_databases_statuses() -> None:
    assert get_args(RobotStatus) == db.ROBOT_STATUSES


def test_every_robot_has_its_row_its_lineage_by_hand_and_its_population_rows(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id, config = _finished_run(client, sessions)
    rows = _all_rows(sessions, run_id)
    assert len(rows) == config.population_size + 3 * config.offspring_size
    with sessions() as session:
        members = session.execute(
            select(db.PopulationMember.robot_id, db.PopulationMember.generation)
            .where(db.PopulationMember.run_id == run_id)
            .order_by(db.PopulationMember.generation)
        ).all()
    deepest = 0
    for robot_id, row in rows.items():
        body = client.get(f"/runs/{run_id}/robots/{robot_id}").json()
        assert body["robot_id"] == robot_id and body["parent_id"] == row.parent_id
        assert body["generation"] == row.generation and body["status"] == row.status == "done"
        assert body["fitness"] == row.fitness and body["evaluations"] == row.evaluations
        assert body["learned_params"] == list(row.learned_params or ())
        assert robot.loads(json.dumps(body["genome"])) == robot.loads(row.genome)
        learned = robot.loads(json.dumps(body["learned_genome"]))
        assert list(robot.parameters(learned)) == body["learned_params"]

        by_hand: list[dict[str, Any]] = []
        parent = row.parent_id
        while parent is not None:
            ancestor = rows[parent]
            by_hand.append(
                {
                    "robot_id": ancestor.robot_id,
                    "generation": ancestor.generation,
                    "fitness": ancestor.fitness,
                }
            )
            parent = ancestor.parent_id
        assert body["lineage"] == by_hand, robot_id
        oldest = by_hand[-1]["generation"] if by_hand else row.generation
        assert oldest == 0, robot_id  # every lineage ends in the initial population
        births = [row.generation, *(a["generation"] for a in by_hand)]
        assert births == sorted(births, reverse=True) and len(set(births)) == len(births)
        deepest = max(deepest, len(by_hand))

        assert body["survived"] == [g for i, g in members if i == robot_id], robot_id
    assert deepest >= 1
    survivors = {i for i, _ in members}
    assert any(rows[i].generation < g for i, g in members)  # elitist: older robots stay
    assert set(rows) - survivors  # and some robots never survive a selection

    best = client.get(f"/runs/{run_id}/best", params={"limit": 3}).json()
    for entry in best:
        detail = client.get(f"/runs/{run_id}/robots/{entry['robot_id']}").json()
        assert {k: v for k, v in detail.items() if k not in ("lineage", "survived")} == entry


def test_samples_are_the_learning_curve_with_the_running_best(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id, config = _finished_run(client, sessions)
    rows = _all_rows(sessions, run_id)
    for robot_id, row in rows.items():
        curve = client.get(f"/runs/{run_id}/robots/{robot_id}/samples").json()
        with sessions() as session:
            stored = session.execute(
                select(db.Sample.idx, db.Sample.params, db.Sample.fitness, db.Sample.zeroed_by)
                .where(db.Sample.run_id == run_id, db.Sample.robot_id == robot_id)
                .order_by(db.Sample.idx)
            ).all()
        assert [(s["idx"], s["params"], s["fitness"], s["zeroed_by"]) for s in curve] == [
            (idx, list(params), fitness, rule) for idx, params, fitness, rule in stored
        ], robot_id
        # every zeroed sample scored 0, and the rules are the paper's (or a blow-up)
        assert all(s["fitness"] == 0.0 for s in curve if s["zeroed_by"])
        assert {s["zeroed_by"] for s in curve} <= {None, "outliers", "fall", "unstable"}
        assert [s["idx"] for s in curve] == list(range(config.learning_budget))
        assert len(curve) == row.evaluations
        fitness = [s["fitness"] for s in curve]
        assert [s["best_so_far"] for s in curve] == list(np.maximum.accumulate(fitness))
        assert curve[-1]["best_so_far"] == max(fitness) == row.fitness, robot_id
        assert curve[0]["params"] == list(robot.parameters(robot.loads(row.genome)))
        assert row.learned_params in {tuple(s["params"]) for s in curve}


def test_mjcf_loads_in_mujoco_with_one_actuator_per_hinge(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id, config = _finished_run(client, sessions)
    preset = get_preset(config.physics)
    rows = _all_rows(sessions, run_id)
    best = client.get(f"/runs/{run_id}/best", params={"limit": 1}).json()[0]["robot_id"]
    for robot_id in (best, 0, max(rows)):
        response = client.get(f"/runs/{run_id}/robots/{robot_id}/mjcf")
        assert response.status_code == 200
        assert response.headers["content-type"] == "application/xml"
        assert response.headers["content-disposition"] == (
            f"attachment; filename=run-{run_id}-robot-{robot_id}.xml"
        )
        genome = robot.loads(rows[robot_id].genome)
        model = mujoco.MjModel.from_xml_string(response.text)
        assert model.nu == robot.develop(genome).hinge_count > 0
        assert model.opt.timestep == preset.timestep  # the run's physics, not the default
        assert response.text == mjcf(robot.develop(genome), preset)  # `robofarm mjcf`'s file
        # The learned controller changes no geometry, so it would give the same file.
        params = rows[robot_id].learned_params
        assert params is not None
        learned = robot.with_parameters(genome, list(params))
        assert mjcf(robot.develop(learned), preset) == response.text


def test_the_listing_pages_through_every_robot_exactly_once(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id, config = _finished_run(client, sessions)
    rows = _all_rows(sessions, run_id)
    seen: list[int] = []
    offset = 0
    while True:
        page = client.get(f"/runs/{run_id}/robots", params={"limit": 5, "offset": offset}).json()
        seen += [r["robot_id"] for r in page]
        offset += 5
        if len(page) < 5:
            break
    assert seen == sorted(rows) and len(seen) == len(set(seen)) == len(rows)

    everything = client.get(f"/runs/{run_id}/robots").json()  # the default limit is 100
    assert [r["robot_id"] for r in everything] == seen
    for listed in everything:
        row = rows[listed["robot_id"]]
        assert listed == {
            "robot_id": row.robot_id,
            "parent_id": row.parent_id,
            "generation": row.generation,
            "status": row.status,
            "fitness": row.fitness,
            "evaluations": row.evaluations,
        }
    for generation in range(config.last_generation + 2):
        born = client.get(f"/runs/{run_id}/robots", params={"generation": generation}).json()
        expected = sorted(i for i, row in rows.items() if row.generation == generation)
        assert [r["robot_id"] for r in born] == expected
    assert born == []  # no robot is born after the last generation
    assert client.get(f"/runs/{run_id}/robots", params={"offset": len(rows)}).json() == []
    two = client.get(f"/runs/{run_id}/robots", params={"generation": 1, "limit": 2, "offset": 1})
    assert [r["robot_id"] for r in two.json()] == sorted(
        i for i, row in rows.items() if row.generation == 1
    )[1:3]


def test_a_pending_robot_has_its_genome_and_no_results_yet(
    client: TestClient, sessions: db.SessionFactory
) -> None:
    run_id = launch(client)["id"]  # queued only: the robot is added by hand
    genome = robot.random_genome(np.random.default_rng(5))
    with sessions() as session:
        db.add_robots(session, run_id, [db.NewRobot(0, None, 0, robot.dumps(genome))])
        session.commit()
    body = client.get(f"/runs/{run_id}/robots/0").json()
    assert body["status"] == "pending" and body["fitness"] is None
    assert body["learned_params"] is None and body["learned_genome"] is None
    assert body["lineage"] == [] and body["survived"] == []
    assert robot.loads(json.dumps(body["genome"])) == genome
    assert client.get(f"/runs/{run_id}/robots/0/samples").json() == []
    model = mujoco.MjModel.from_xml_string(client.get(f"/runs/{run_id}/robots/0/mjcf").text)
    assert model.nu == robot.develop(genome).hinge_count
    assert client.get(f"/runs/{run_id}/robots").json() == [
        {
            "robot_id": 0,
            "parent_id": None,
            "generation": 0,
            "status": "pending",
            "fitness": None,
            "evaluations": None,
        }
    ]


def test_an_unknown_robot_or_run_is_404_naming_it(client: TestClient) -> None:
    run_id = launch(client)["id"]  # queued: no robot yet
    for suffix in ("", "/samples", "/mjcf"):
        response = client.get(f"/runs/{run_id}/robots/7{suffix}")
        assert response.status_code == 404, suffix
        assert response.json() == {"detail": f"run {run_id}: no robot 7"}, suffix
        response = client.get(f"/runs/987/robots/7{suffix}")
        assert response.status_code == 404, suffix
        assert response.json() == {"detail": "run 987: no such run"}, suffix
    response = client.get("/runs/987/robots")
    assert response.status_code == 404
    assert response.json() == {"detail": "run 987: no such run"}
    assert client.get(f"/runs/{run_id}/robots").json() == []


def test_bad_robot_ids_and_listing_values_are_422_naming_them(client: TestClient) -> None:
    for url, loc in [
        ("/runs/1/robots/-1", ["path", "robot_id"]),
        ("/runs/1/robots/-1/samples", ["path", "robot_id"]),
        ("/runs/1/robots/-1/mjcf", ["path", "robot_id"]),
        ("/runs/1/robots/abc", ["path", "robot_id"]),
        ("/runs/1/robots/2147483648", ["path", "robot_id"]),  # beyond the id column
        ("/runs/0/robots/1", ["path", "run_id"]),
        ("/runs/0/robots", ["path", "run_id"]),
        ("/runs/1/robots?limit=0", ["query", "limit"]),
        ("/runs/1/robots?limit=1001", ["query", "limit"]),
        ("/runs/1/robots?limit=many", ["query", "limit"]),
        ("/runs/1/robots?offset=-1", ["query", "offset"]),
        ("/runs/1/robots?generation=-1", ["query", "generation"]),
        ("/runs/1/robots?generation=2147483648", ["query", "generation"]),
    ]:
        response = client.get(url)
        assert response.status_code == 422, url  # whether or not run 1 exists
        assert [e["loc"] for e in response.json()["detail"]] == [loc], url
