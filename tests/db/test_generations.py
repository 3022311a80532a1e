"""Generations (population + statistics), diversity, progress and the canonical dump."""

from __future__ import annotations

import random
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from sqlalchemy import update

from robofarm import db

STATS = db.GenerationStats(best=3.0, mean=2.0, std=0.5, best_so_far=3.0, wall_seconds=12.0)


def _result(fitness: float, rng: random.Random, node: str) -> db.RobotResult:
    """A result whose deterministic part depends on ``fitness`` only; timings on ``rng``."""
    return db.RobotResult(
        fitness=fitness,
        learned_params=[fitness / 3, 1.0 - fitness],
        evaluations=3,
        unstable_samples=int(fitness * 10) % 2,
        samples=[([fitness, k / 7], fitness - 0.1 * k) for k in range(3)],
        simulation_seconds=rng.random(),
        optimizer_seconds=rng.random(),
        wall_seconds=rng.random() + 1,
        node=node,
    )


def simulate_run(sessions: db.SessionFactory, seed: int, *, order: int, node: str) -> int:
    """A two-generation run whose content is a function of ``seed`` alone; ``order``
    shuffles the order results arrive in and ``node`` the host names, as on a real farm."""
    model = random.Random(seed)
    arrival = random.Random(order)
    config = {"survivor_selection": "elitist", "population_size": 4, "learning_budget": 3}
    with sessions() as session:
        run_id = db.create_run(session, config=config, seed=seed, name=f"order {order}")
        assert db.claim_run(session, run_id, node, 60)
        session.commit()
    population: list[tuple[int, float]] = []
    best_so_far = float("-inf")
    evaluations = 0
    for generation, ids in ((0, range(4)), (1, range(4, 8))):
        parents: list[int | None] = [r for r, _ in population] or [None] * 4
        news = [
            db.NewRobot(robot_id, parents[i], generation, f'{{"g": {model.random()!r}}}')
            for i, robot_id in enumerate(ids)
        ]
        fitness = {robot_id: round(model.uniform(0, 3), 6) for robot_id in ids}
        with sessions() as session:
            db.add_robots(session, run_id, news)
            session.commit()
        for robot_id in arrival.sample(list(ids), len(ids)):
            with sessions() as session:
                db.record_result(
                    session, run_id, robot_id, _result(fitness[robot_id], arrival, node)
                )
                session.commit()
        population = sorted([*population, *fitness.items()], key=lambda item: (-item[1], item[0]))[
            :4
        ]
        values = [f for _, f in population]
        best_so_far = max(best_so_far, values[0])
        evaluations += 3 * len(ids)
        mean = sum(values) / 4
        stats = db.GenerationStats(
            best=values[0],
            mean=mean,
            std=(sum((v - mean) ** 2 for v in values) / 4) ** 0.5,
            best_so_far=best_so_far,
            wall_seconds=arrival.random() * 100,
        )
        members = [(robot_id, rank) for rank, (robot_id, _) in enumerate(population)]
        with sessions() as session:
            db.write_generation(session, run_id, generation, members, stats, evaluations)
            session.commit()
    with sessions() as session:
        for generation in arrival.sample([0, 1], 2):
            db.set_diversity(
                session, run_id, generation, 1.0 + generation / 3, paper=2.0 + generation / 7
            )
        db.set_run_status(session, run_id, "finished")
        session.commit()
    return run_id


def _dump(sessions: db.SessionFactory, run_id: int) -> dict[str, object]:
    with sessions() as session:
        return db.dump_run(session, run_id)


def test_dump_run_is_identical_for_identical_runs(sessions: db.SessionFactory) -> None:
    first = simulate_run(sessions, seed=7, order=1, node="alpha")
    second = simulate_run(sessions, seed=7, order=2, node="beta")
    other = simulate_run(sessions, seed=8, order=1, node="alpha")
    dump = _dump(sessions, first)
    assert dump == _dump(sessions, second)
    assert dump != _dump(sessions, other)
    assert dump["run"] == {
        "seed": 7,
        "config": {"survivor_selection": "elitist", "population_size": 4, "learning_budget": 3},
        "status": "finished",
        "generation": 1,
        "evaluations": 24,
    }
    assert len(dump["robots"]) == 8  # type: ignore[arg-type]
    assert len(dump["samples"]) == 24  # type: ignore[arg-type]
    assert len(dump["population"]) == 8  # type: ignore[arg-type]
    with sessions() as session, pytest.raises(db.NotFoundError):
        db.dump_run(session, 10**6)


@pytest.mark.postgres
def test_dump_run_is_identical_across_sqlite_and_postgres(
    tmp_path: Path, sqlite_template: Path, pg_migrated_url: str
) -> None:
    path = tmp_path / "x.sqlite"
    shutil.copyfile(sqlite_template, path)
    dumps = []
    for url in (f"sqlite:///{path}", pg_migrated_url):
        engine = db.make_engine(url)
        sessions = db.session_factory(engine)
        run_id = simulate_run(sessions, seed=11, order=3, node="n")
        dumps.append(_dump(sessions, run_id))
        with sessions() as session:
            db.delete_run(session, run_id)
            session.commit()
        engine.dispose()
    assert dumps[0] == dumps[1]


def test_population_stats_and_progress(sessions: db.SessionFactory) -> None:
    run_id = simulate_run(sessions, seed=3, order=0, node="n")
    with sessions() as session:
        population = db.population(session, run_id, 1)
        stats = db.generation_stats(session, run_id)
        progress = db.run_progress(session, run_id)
        run = db.get_run(session, run_id)
    fitness = [r.fitness or 0.0 for r in population]
    assert fitness == sorted(fitness, reverse=True) and len(fitness) == 4
    assert [s.generation for s in stats] == [0, 1]
    assert stats[1].best == fitness[0] and stats[1].evaluations == 24
    assert [s.diversity for s in stats] == [1.0, 1.0 + 1 / 3]
    assert [s.diversity_paper for s in stats] == [2.0, 2.0 + 1 / 7]
    assert stats[0].created_at.utcoffset() is not None
    assert run is not None and (run.generation, run.evaluations) == (1, 24)
    assert progress == {
        "run_id": run_id,
        "status": "finished",
        "generation": 1,
        "evaluations": 24,
        "current_generation": 1,
        "robots": {"pending": 0, "done": 4, "failed": 0, "total": 4},
    }


def _run_with_robots(
    sessions: db.SessionFactory, make_run: Callable[..., int], ids: range, *, pending: int = 0
) -> int:
    run_id = make_run()
    with sessions() as session:
        db.add_robots(session, run_id, [db.NewRobot(i, None, 0, "{}") for i in ids])
        for i in list(ids)[pending:]:
            outcome = db.RobotResult(float(i), [], 1, 0, [], 0.0, 0.0, 0.0)
            db.record_result(session, run_id, i, outcome)
        session.commit()
    return run_id


def test_write_generation_is_idempotent(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = _run_with_robots(sessions, make_run, range(3))
    members = [(2, 0), (1, 1), (0, 2)]
    with sessions() as session:
        assert db.write_generation(session, run_id, 0, members, STATS, 9)
        session.commit()
        # Same data (members in another order, another wall time): a no-op.
        again = db.GenerationStats(3.0, 2.0, 0.5, 3.0, wall_seconds=99.0)
        assert not db.write_generation(session, run_id, 0, members[::-1], again, 9)
        session.commit()
        stats = db.generation_stats(session, run_id)
        assert [(s.generation, s.wall_seconds) for s in stats] == [(0, 12.0)]
        with pytest.raises(ValueError, match="already written with different mean"):
            db.write_generation(
                session, run_id, 0, members, db.GenerationStats(3, 2.5, 0.5, 3, 1), 9
            )
        with pytest.raises(ValueError, match="already written with different evaluations"):
            db.write_generation(session, run_id, 0, members, STATS, 10)
        with pytest.raises(ValueError, match="already written with different members"):
            db.write_generation(session, run_id, 0, [(2, 1), (1, 0), (0, 2)], STATS, 9)
        assert [r.robot_id for r in db.population(session, run_id, 0)] == [2, 1, 0]


def test_write_generation_refuses_out_of_order_and_unknown_members(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = _run_with_robots(sessions, make_run, range(3), pending=1)
    with sessions() as session:
        with pytest.raises(ValueError, match="the next one is 0, got 1"):
            db.write_generation(session, run_id, 1, [(1, 0)], STATS, 3)
        with pytest.raises(ValueError, match=r"members: robots \[7\] are not in run"):
            db.write_generation(session, run_id, 0, [(1, 0), (7, 1)], STATS, 3)
        with pytest.raises(ValueError, match=r"members: robots \[0\] .* have no result yet"):
            db.write_generation(session, run_id, 0, [(1, 0), (0, 1)], STATS, 3)
        with pytest.raises(ValueError, match="members: a generation's population cannot be"):
            db.write_generation(session, run_id, 0, [], STATS, 3)
        with pytest.raises(ValueError, match=r"members\[1\]: rank 0 appears twice"):
            db.write_generation(session, run_id, 0, [(1, 0), (2, 0)], STATS, 3)
        with pytest.raises(ValueError, match=r"members\[1\]: robot 1 appears twice"):
            db.write_generation(session, run_id, 0, [(1, 0), (1, 1)], STATS, 3)
        nan = db.GenerationStats(float("nan"), 0, 0, 0, 0)
        with pytest.raises(ValueError, match=r"stats\.best: must be finite"):
            db.write_generation(session, run_id, 0, [(1, 0)], nan, 3)
        with pytest.raises(ValueError, match="evaluations: must be >= 0"):
            db.write_generation(session, run_id, 0, [(1, 0)], STATS, -1)
        with pytest.raises(db.NotFoundError, match="run_id: no run"):
            db.write_generation(session, 10**6, 0, [(1, 0)], STATS, 3)


def test_diversity_is_filled_later(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = _run_with_robots(sessions, make_run, range(2))
    with sessions() as session:
        assert db.generations_missing_diversity(session, run_id) == []
        db.write_generation(session, run_id, 0, [(0, 0), (1, 1)], STATS, 2)
        session.commit()
        assert db.generations_missing_diversity(session, run_id) == [0]
        db.set_diversity(session, run_id, 0, 4.5, paper=6.25)
        session.commit()
        assert db.generations_missing_diversity(session, run_id) == []
        stats = db.generation_stats(session, run_id)[0]
        assert (stats.diversity, stats.diversity_paper) == (4.5, 6.25)
        with pytest.raises(db.NotFoundError, match=r"generation: run .* has no generation 3"):
            db.set_diversity(session, run_id, 3, 1.0, paper=1.0)
        with pytest.raises(ValueError, match="paper"):
            db.set_diversity(session, run_id, 0, 1.0, paper=float("nan"))


def test_generation_without_paper_diversity_is_missing(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    """A generation recorded before revision 0002 has zss diversity only: it is listed, so
    a resumed run fills in the paper's measure too."""
    run_id = _run_with_robots(sessions, make_run, range(2))
    with sessions() as session:
        db.write_generation(session, run_id, 0, [(0, 0), (1, 1)], STATS, 2)
        session.execute(
            update(db.GenerationStat)
            .where(db.GenerationStat.run_id == run_id)
            .values(diversity=3.0, diversity_paper=None)
        )
        session.commit()
        assert db.generations_missing_diversity(session, run_id) == [0]


def test_progress_of_a_generation_in_flight(
    sessions: db.SessionFactory, make_run: Callable[..., int]
) -> None:
    run_id = make_run()
    with sessions() as session:
        assert db.run_progress(session, run_id)["current_generation"] == 0
        db.add_robots(session, run_id, [db.NewRobot(i, None, 0, "{}") for i in range(3)])
        failed = db.RobotResult(0.0, [], 1, 0, [], 0.0, 0.0, 0.0, failed=True, error="x")
        db.record_result(session, run_id, 0, failed)
        db.record_result(session, run_id, 1, db.RobotResult(1.0, [], 1, 0, [], 0.0, 0.0, 0.0))
        session.commit()
        progress = db.run_progress(session, run_id)
        with pytest.raises(db.NotFoundError):
            db.run_progress(session, 10**6)
    assert progress["generation"] == -1 and progress["current_generation"] == 0
    assert progress["robots"] == {"pending": 1, "done": 1, "failed": 1, "total": 3}
