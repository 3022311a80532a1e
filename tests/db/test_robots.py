"""Robots: idempotent inserts, results recorded exactly once, snapshots, cascades."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy import func, select, text

from robofarm import db


def genome(robot_id: int) -> str:
    # Deliberately not in json.dumps' canonical spacing: the exact text must come back.
    return '{"core":  {"id": ' + str(robot_id) + ', "children": [ ]}, "phase": 0.1}'


def result(fitness: float = 1.5, *, n: int = 3, failed: bool = False) -> db.RobotResult:
    return db.RobotResult(
        fitness=fitness,
        learned_params=[0.25, -1.0 / 3.0],
        evaluations=n,
        unstable_samples=1,
        samples=[([0.1 * k, 0.2], fitness - k) for k in range(n)],
        simulation_seconds=2.0,
        optimizer_seconds=0.5,
        wall_seconds=2.6,
        node="node-a",
        failed=failed,
        error="did not develop" if failed else None,
    )


def robots(*ids: int, generation: int = 0) -> list[db.NewRobot]:
    return [db.NewRobot(i, None if generation == 0 else 0, generation, genome(i)) for i in ids]


def test_add_robots_is_idempotent(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        assert db.add_robots(session, run_id, robots(0, 1, 2)) == 3
        session.commit()
        assert db.add_robots(session, run_id, robots(0, 1, 2)) == 0
        assert db.add_robots(session, run_id, robots(2, 3)) == 1  # resume adds the rest
        assert db.add_robots(session, run_id, []) == 0
        session.commit()
        rows = db.robots_of_generation(session, run_id, 0)
    assert [r.robot_id for r in rows] == [0, 1, 2, 3]
    assert all(r.status == "pending" and r.fitness is None for r in rows)
    assert rows[1].genome == genome(1)
    assert rows[0].unstable_samples == 0 and rows[0].learned_params is None


@pytest.mark.parametrize("field", ["genome", "parent_id", "generation"])
def test_add_robots_refuses_a_different_robot_under_an_existing_id(
    sessions: db.SessionFactory, make_run: Callable[..., int], field: str
) -> None:
    run_id = make_run()
    original = db.NewRobot(5, 1, 1, genome(5))
    changed = {
        "genome": db.NewRobot(5, 1, 1, genome(6)),
        "parent_id": db.NewRobot(5, 2, 1, genome(5)),
        "generation": db.NewRobot(5, 1, 2, genome(5)),
    }[field]
    with sessions() as session:
        db.add_robots(session, run_id, [original])
        session.commit()
        with pytest.raises(ValueError, match=f"robot 5 of run {run_id} .* different {field}"):
            db.add_robots(session, run_id, [db.NewRobot(4, 1, 1, genome(4)), changed])
        session.rollback()
        assert [r.robot_id for r in db.pending_robots(session, run_id)] == [5]


@pytest.mark.parametrize(
    ("new", "message"),
    [
        ([db.NewRobot(1, None, 0, "{}"), db.NewRobot(1, None, 0, "{}")], r"robots\[1\]\.robot_id"),
        ([db.NewRobot(1, None, 0, "{not json")], r"robots\[0\]\.genome: not valid JSON"),
        ([db.NewRobot(-1, None, 0, "{}")], r"robots\[0\]\.robot_id: must be >= 0"),
        ([db.NewRobot(1, None, -1, "{}")], r"robots\[0\]\.generation: must be >= 0"),
        ([db.NewRobot(2**31, None, 0, "{}")], r"robots\[0\]\.robot_id: .* 32-bit"),
        ([(1, None, 0, "{}")], r"robots\[0\]: expected NewRobot"),
        (db.NewRobot(1, None, 0, "{}"), "robots: expected a sequence"),
    ],
)
def test_add_robots_validates(
    sessions: db.SessionFactory, make_run: Callable[..., int], new: object, message: str
) -> None:
    run_id = make_run()
    with sessions() as session, pytest.raises(ValueError, match=message):
        db.add_robots(session, run_id, new)  # type: ignore[arg-type]


def test_add_robots_to_missing_run(sessions: db.SessionFactory) -> None:
    with sessions() as session, pytest.raises(db.NotFoundError, match="run_id: no run"):
        db.add_robots(session, 10**6, robots(0))


def test_record_result_exactly_once(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        db.add_robots(session, run_id, robots(0, 1))
        session.commit()
        assert db.record_result(session, run_id, 0, result(1.5))
        session.commit()
        before = db.get_robot(session, run_id, 0)
        # A second (retried or duplicated) delivery changes nothing, not even with other data.
        assert not db.record_result(session, run_id, 0, result(9.0, n=5))
        session.commit()
        after = db.get_robot(session, run_id, 0)
        samples = db.robot_samples(session, run_id, 0)
        pending = db.pending_robots(session, run_id)
    assert before == after
    assert after is not None
    assert (after.status, after.fitness, after.evaluations, after.unstable_samples) == (
        "done",
        1.5,
        3,
        1,
    )
    assert after.learned_params == (0.25, -1.0 / 3.0)
    assert (after.node, after.wall_seconds, after.error) == ("node-a", 2.6, None)
    assert after.finished_at is not None and after.finished_at >= after.created_at
    assert [(s.idx, s.params, s.fitness) for s in samples] == [
        (0, (0.0, 0.2), 1.5),
        (1, (0.1, 0.2), 0.5),
        (2, (0.2, 0.2), -0.5),
    ]
    assert [r.robot_id for r in pending] == [1]


def test_samples_record_which_fitness_rule_zeroed_them(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    zeroed = replace(result(0.0), sample_zeroed_by=["outliers", None, "fall"])
    with sessions() as session:
        db.add_robots(session, run_id, robots(0, 1, 2))
        assert db.record_results(session, run_id, [(0, zeroed), (1, result())]) == [True, True]
        session.commit()
        assert [s.zeroed_by for s in db.robot_samples(session, run_id, 0)] == [
            "outliers",
            None,
            "fall",
        ]
        assert [s.zeroed_by for s in db.robot_samples(session, run_id, 1)] == [None] * 3
        with pytest.raises(ValueError, match="sample_zeroed_by: expected one entry per sample"):
            db.record_result(session, run_id, 2, replace(result(), sample_zeroed_by=["fall"]))
        with pytest.raises(ValueError, match=r"sample_zeroed_by\[1\]: must be None or one of"):
            db.record_result(
                session, run_id, 2, replace(result(), sample_zeroed_by=[None, "ice", None])
            )


def test_failed_result(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    run_id = make_run()
    with sessions() as session:
        db.add_robots(session, run_id, robots(0))
        failed = db.RobotResult(0.0, [], 30, 0, [], 0.0, 0.0, 0.1, "n", True, "bad genome")
        assert db.record_result(session, run_id, 0, failed)
        assert not db.record_result(session, run_id, 0, result())
        session.commit()
        row = db.get_robot(session, run_id, 0)
    assert row is not None
    assert (row.status, row.error, row.fitness, row.learned_params) == (
        "failed",
        "bad genome",
        0.0,
        (),
    )


def test_record_result_errors(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    run_id = make_run()
    with sessions() as session:
        db.add_robots(session, run_id, robots(0))
        session.commit()
        with pytest.raises(db.NotFoundError, match="robot_id: no robot 7"):
            db.record_result(session, run_id, 7, result())
        with pytest.raises(ValueError, match=r"result\.fitness: must be finite"):
            db.record_result(session, run_id, 0, result(float("nan")))
        bad = db.RobotResult(1.0, [float("inf")], 1, 0, [], 0.0, 0.0, 0.0)
        with pytest.raises(ValueError, match=r"result.learned_params\[0\]: must be finite"):
            db.record_result(session, run_id, 0, bad)
        bad = db.RobotResult(1.0, [], 1, 0, [([1.0], 1.0, 2.0)], 0.0, 0.0, 0.0)  # type: ignore[list-item]
        with pytest.raises(ValueError, match=r"result.samples\[0\]: expected a \(params"):
            db.record_result(session, run_id, 0, bad)
        session.rollback()
        row = db.get_robot(session, run_id, 0)
    assert row is not None and row.status == "pending"


def test_get_robot_and_best_robots(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        db.add_robots(session, run_id, robots(0, 1, 2, 3))
        for robot_id, fitness in [(0, 1.0), (1, 3.0), (2, 3.0)]:
            db.record_result(session, run_id, robot_id, result(fitness))
        session.commit()
        assert db.get_robot(session, run_id, 99) is None
        best = db.best_robots(session, run_id, limit=2)
    assert [(r.robot_id, r.fitness) for r in best] == [(1, 3.0), (2, 3.0)]


def test_lineage_walks_parents_back_to_generation_0_and_stops_at_damaged_rows(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    family = [  # (robot_id, parent_id, generation)
        (0, None, 0),
        (1, None, 0),
        (4, 0, 1),
        (7, 4, 2),
        (9, 7, 3),
        (10, 1, 3),  # an old parent: elitist selection keeps robots for many generations
        (11, 55, 3),  # a parent that is not there (parent_id is no foreign key)
        (12, 13, 3),  # a "parent" born later: a walk that followed it could loop
        (13, 12, 4),
    ]
    with sessions() as session:
        db.add_robots(
            session,
            run_id,
            [db.NewRobot(i, parent, gen, genome(i)) for i, parent, gen in family],
        )
        db.record_result(session, run_id, 4, result(2.5))
        session.commit()
        lineage = db.robot_lineage(session, run_id, 9)
        assert [(a.robot_id, a.generation) for a in lineage] == [(7, 2), (4, 1), (0, 0)]
        assert [a.parent_id for a in lineage] == [4, 0, None]
        assert lineage[1].fitness == 2.5 and lineage[1].status == "done"
        assert lineage[1].evaluations == 3 and lineage[0].fitness is None
        assert [a.robot_id for a in db.robot_lineage(session, run_id, 10)] == [1]
        assert db.robot_lineage(session, run_id, 0) == []
        assert db.robot_lineage(session, run_id, 11) == []
        assert db.robot_lineage(session, run_id, 12) == []
        assert [a.robot_id for a in db.robot_lineage(session, run_id, 13)] == [12]
        with pytest.raises(db.NotFoundError, match="no robot 99 in run"):
            db.robot_lineage(session, run_id, 99)


def test_survived_generations_are_the_population_rows(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    stats = db.GenerationStats(best=1, mean=1, std=0, best_so_far=1, wall_seconds=1)
    with sessions() as session:
        db.add_robots(session, run_id, robots(0, 1, 2))
        for robot_id in (0, 1, 2):
            db.record_result(session, run_id, robot_id, result(1.0))
        db.write_generation(session, run_id, 0, [(0, 0), (1, 1)], stats, evaluations=3)
        db.write_generation(session, run_id, 1, [(1, 0), (2, 1)], stats, evaluations=3)
        db.write_generation(session, run_id, 2, [(1, 0), (0, 1)], stats, evaluations=3)
        session.commit()
        assert db.survived_generations(session, run_id, 0) == [0, 2]
        assert db.survived_generations(session, run_id, 1) == [0, 1, 2]
        assert db.survived_generations(session, run_id, 2) == [1]
        assert db.survived_generations(session, run_id, 99) == []


def test_list_robots_pages_by_robot_id(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id, other = make_run(), make_run()
    with sessions() as session:
        db.add_robots(session, run_id, robots(0, 1, 2) + robots(3, 4, 5, 6, generation=1))
        db.add_robots(session, other, robots(0, 1))
        db.record_result(session, run_id, 4, result(0.5))
        session.commit()
        pages = [db.list_robots(session, run_id, limit=3, offset=k) for k in (0, 3, 6, 9)]
        assert [[r.robot_id for r in page] for page in pages] == [[0, 1, 2], [3, 4, 5], [6], []]
        assert pages[1][1] == db.RobotSummary(
            robot_id=4, parent_id=0, generation=1, status="done", fitness=0.5, evaluations=3
        )
        born = db.list_robots(session, run_id, generation=1, limit=2, offset=1)
        assert [r.robot_id for r in born] == [4, 5]
        assert db.list_robots(session, run_id, generation=7) == []
        for bad in ({"limit": 0}, {"offset": -1}, {"generation": -1}, {"limit": True}):
            with pytest.raises(ValueError, match=next(iter(bad))):
                db.list_robots(session, run_id, **bad)  # type: ignore[arg-type]


def test_delete_run_cascades(sessions: db.SessionFactory, make_run: Callable[..., int]) -> None:
    doomed, kept = make_run(), make_run()
    for run_id in (doomed, kept):
        with sessions() as session:
            db.add_robots(session, run_id, robots(0, 1))
            db.record_result(session, run_id, 0, result(2.0))
            db.record_result(session, run_id, 1, result(1.0))
            stats = db.GenerationStats(2.0, 1.5, 0.5, 2.0, 1.0)
            db.write_generation(session, run_id, 0, [(0, 0), (1, 1)], stats, 6)
            session.commit()
    with sessions() as session:
        assert db.delete_run(session, doomed)
        assert not db.delete_run(session, doomed)
        session.commit()
    tables = ["robots", "samples", "population", "generation_stats"]
    with sessions() as session:
        for table in tables:
            count = session.execute(
                text(f"SELECT count(*) FROM {table} WHERE run_id = :r"), {"r": doomed}
            ).scalar_one()
            assert count == 0, table
        assert db.get_run(session, doomed) is None
        assert len(db.population(session, kept, 0)) == 2
        assert len(db.robot_samples(session, kept, 0)) == 3
    # The cascade is the database's, not the ORM's: plain SQL deletes everything too.
    with sessions() as session:
        session.execute(text("DELETE FROM runs WHERE id = :r"), {"r": kept})
        session.commit()
        assert session.execute(select(func.count()).select_from(db.Sample)).scalar_one() == 0


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    fitness=st.floats(allow_nan=False, allow_infinity=False),
    params=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), max_size=5),
    text_genome=st.dictionaries(st.text(max_size=5), st.integers() | st.text(max_size=5)),
)
def test_values_round_trip_exactly(
    sessions: db.SessionFactory,
    make_run: Callable[..., int],
    fitness: float,
    params: list[float],
    text_genome: dict[str, object],
) -> None:
    run_id = make_run()
    given_genome = json.dumps(text_genome, ensure_ascii=False, indent=1)
    outcome = db.RobotResult(fitness, params, 1, 0, [(params, fitness)], 0.0, 0.0, 0.0)
    with sessions() as session:
        db.add_robots(session, run_id, [db.NewRobot(0, None, 0, given_genome)])
        db.record_result(session, run_id, 0, outcome)
        session.commit()
        row = db.get_robot(session, run_id, 0)
        samples = db.robot_samples(session, run_id, 0)
    assert row is not None
    assert row.genome == given_genome
    assert row.fitness == fitness and row.learned_params == tuple(params)
    assert samples[0].params == tuple(params) and samples[0].fitness == fitness
