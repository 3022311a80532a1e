"""The runner against a real database: every robot persisted, deterministic, resumable."""

from __future__ import annotations

import random
import threading
from collections.abc import Iterator, Sequence
from dataclasses import astuple

import pytest
from sqlalchemy import update

from robofarm import db, robot
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.errors import RunCancelled
from robofarm.coordinator.population_diversity import population_diversity
from robofarm.coordinator.runner import Coordinator, LeaseError
from robofarm.worker.task import TaskRequest, TaskResult
from tests.conftest import TINY, Crash, CrashingDispatcher


class ShuffledDispatcher:
    """Returns each batch's results in a seeded random order, as a farm would."""

    def __init__(self, seed: int) -> None:
        self._random = random.Random(seed)
        self._local = LocalDispatcher()

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        order = list(requests)
        self._random.shuffle(order)
        yield from self._local.run(order)

    def close(self) -> None:
        return None


def _new_run(sessions: db.SessionFactory, **overrides: object) -> int:
    config = build_config(preset="quick", overrides={**TINY, **overrides})
    with sessions() as session:
        run_id = db.create_run(
            session, config=config.model_dump(mode="json"), seed=config.seed, name=None
        )
        session.commit()
    return run_id


def _sessions(url: str) -> db.SessionFactory:
    engine = db.make_engine(url)
    db.migrate(engine)
    return db.session_factory(engine)


def _dump(sessions: db.SessionFactory, run_id: int) -> dict:
    with sessions() as session:
        return db.dump_run(session, run_id)


def test_a_run_persists_every_robot_sample_population_and_statistic(database_url: str) -> None:
    sessions = _sessions(database_url)
    run_id = _new_run(sessions)
    state = Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    assert state.generation == 2
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None and run.status == "finished" and run.lease_owner is None
        assert run.generation == 2 and run.evaluations == 3 * 4 * 2
        robots = [r for g in range(3) for r in db.robots_of_generation(session, run_id, g)]
        assert [r.robot_id for r in robots] == list(range(12))
        assert all(r.status == "done" and r.fitness is not None for r in robots)
        assert all(r.parent_id is None for r in robots[:4])
        assert all(r.parent_id is not None for r in robots[4:])
        stats = db.generation_stats(session, run_id)
        assert [s.generation for s in stats] == [0, 1, 2]
        assert all(s.diversity is not None and s.diversity >= 0 for s in stats)
        for s in stats:  # both measures, of that generation's population's genomes
            genomes = [robot.loads(m.genome) for m in db.population(session, run_id, s.generation)]
            assert (s.diversity, s.diversity_paper) == astuple(population_diversity(genomes))
        assert [s.evaluations for s in stats] == [8, 16, 24]
        best_so_far = [s.best_so_far for s in stats]
        assert best_so_far == sorted(best_so_far)
        for g in range(3):
            members = db.population(session, run_id, g)
            assert len(members) == 4
            fitness = [m.fitness for m in members]
            assert fitness == sorted(fitness, reverse=True)
    dump = _dump(sessions, run_id)
    per_robot: dict[int, list[float]] = {}
    for sample in dump["samples"]:
        per_robot.setdefault(sample["robot_id"], []).append(sample["fitness"])
    assert per_robot  # robots with hinges learned
    for r in dump["robots"]:
        if r["robot_id"] in per_robot:
            assert len(per_robot[r["robot_id"]]) == 2
            assert r["fitness"] == max(per_robot[r["robot_id"]])


def test_every_robot_has_one_sample_per_evaluation_even_without_hinges(sqlite_url: str) -> None:
    """docs/schema.md: samples hold every evaluation a robot is charged. Genomes of one or
    two modules: generation 0 is bare cores, and offspring gain a brick or a hinge."""
    sessions = _sessions(sqlite_url)
    settings = {"seed": 3, "min_initial_size": 1, "max_size": 2, "generations": 3}
    run_id = _new_run(sessions, **settings)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    dump = _dump(sessions, run_id)
    counts: dict[int, int] = {}
    for sample in dump["samples"]:
        counts[sample["robot_id"]] = counts.get(sample["robot_id"], 0) + 1
    hingeless = [r for r in dump["robots"] if not robot.parameters(robot.loads(r["genome"]))]
    assert hingeless and len(hingeless) < len(dump["robots"])  # both kinds in the run
    for r in dump["robots"]:
        assert r["status"] == "done"
        assert counts.get(r["robot_id"], 0) == r["evaluations"] == 2, r["robot_id"]
    with sessions() as session:
        run = db.get_run(session, run_id)
    assert run is not None and run.evaluations == len(dump["samples"])
    again = _new_run(sessions, **settings)
    Coordinator(sessions=sessions, dispatcher=ShuffledDispatcher(2)).run(again)
    assert _dump(sessions, again) == dump


def test_progress_reports_count_the_whole_run_and_mark_each_generation_once(
    sqlite_url: str,
) -> None:
    """4 robots in generation 0, then 2 offspring per generation: the report closing a
    generation counts its offspring, not its population of 4 (the count went back)."""
    from robofarm.coordinator.runner import Progress

    sessions = _sessions(sqlite_url)
    run_id = _new_run(sessions, offspring_size=2, generations=3)
    seen: list[Progress] = []
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), progress=seen.append).run(run_id)
    evaluations = [p.evaluations for p in seen]
    assert evaluations == sorted(evaluations) and evaluations[-1] == seen[-1].max_evaluations
    closing = [p for p in seen if p.generation_done]
    assert [p.generation for p in closing] == [0, 1, 2, 3]
    assert [p.evaluations for p in closing] == [8, 12, 16, 20]
    assert [(p.run_robots_done, p.run_robots_total) for p in closing] == [
        (4, 10),
        (6, 10),
        (8, 10),
        (10, 10),
    ]
    assert [p.run_robots_done for p in seen] == sorted(p.run_robots_done for p in seen)


def test_same_seed_same_database_whatever_the_result_order(sqlite_url: str) -> None:
    sessions = _sessions(sqlite_url)
    first = _new_run(sessions, seed=11)
    second = _new_run(sessions, seed=11)
    other = _new_run(sessions, seed=12)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(first)
    Coordinator(sessions=sessions, dispatcher=ShuffledDispatcher(5)).run(second)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(other)
    assert _dump(sessions, first) == _dump(sessions, second)
    assert _dump(sessions, first) != _dump(sessions, other)


@pytest.mark.parametrize("crash_after", [0, 3, 4, 7, 11])
def test_a_crashed_run_resumes_to_the_same_database(sqlite_url: str, crash_after: int) -> None:
    sessions = _sessions(sqlite_url)
    reference = _new_run(sessions, seed=21)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    run_id = _new_run(sessions, seed=21)
    crashing = Coordinator(
        sessions=sessions, dispatcher=CrashingDispatcher(crash_after), lease_ttl=0.3
    )
    with pytest.raises(Crash):
        crashing.run(run_id)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), lease_ttl=0.3).run(run_id)
    assert _dump(sessions, run_id) == _dump(sessions, reference)


def test_a_resumed_run_fills_in_the_paper_diversity_it_lacks(sqlite_url: str) -> None:
    """Generations recorded before ``diversity_paper`` existed (revision 0002) have zss
    diversity only; resuming the run computes the paper's measure for them."""
    sessions = _sessions(sqlite_url)
    run_id = _new_run(sessions, seed=23)
    crashing = Coordinator(sessions=sessions, dispatcher=CrashingDispatcher(4), lease_ttl=0.3)
    with pytest.raises(Crash):
        crashing.run(run_id)
    with sessions() as session:
        session.execute(
            update(db.GenerationStat)
            .where(db.GenerationStat.run_id == run_id)
            .values(diversity_paper=None)
        )
        session.commit()
        assert db.generations_missing_diversity(session, run_id) == [0]
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), lease_ttl=0.3).run(run_id)
    with sessions() as session:
        assert db.generations_missing_diversity(session, run_id) == []
        first = db.generation_stats(session, run_id)[0]
        genomes = [robot.loads(m.genome) for m in db.population(session, run_id, 0)]
    assert first.diversity_paper == population_diversity(genomes).paper


def test_a_held_lease_keeps_a_second_coordinator_out(sqlite_url: str) -> None:
    sessions = _sessions(sqlite_url)
    run_id = _new_run(sessions)
    with sessions() as session:
        assert db.claim_run(session, run_id, "someone-else", 600.0)
        session.commit()
    with pytest.raises(LeaseError, match=f"run {run_id}"):
        Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)


def test_cancelling_a_run_stops_its_coordinator_and_keeps_what_was_done(sqlite_url: str) -> None:
    sessions = _sessions(sqlite_url)
    run_id = _new_run(sessions, generations=6)

    class CancelAfter:
        """Cancels the run (as `robofarm cancel` does) once three robots are back."""

        def __init__(self) -> None:
            self._local = LocalDispatcher()
            self.seen = 0

        def run(
            self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
        ) -> Iterator[TaskResult]:
            for result in self._local.run(requests, stop=stop):
                self.seen += 1
                if self.seen == 3:
                    with sessions() as session:
                        db.set_run_status(session, run_id, "cancelled")
                        session.commit()
                yield result

        def close(self) -> None:
            return None

    dispatcher = CancelAfter()
    with pytest.raises(RunCancelled, match=f"run {run_id}: cancelled"):
        Coordinator(sessions=sessions, dispatcher=dispatcher, lease_ttl=0.3).run(run_id)
    assert dispatcher.seen < 4 * 7  # stopped long before the six generations were done
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None and run.status == "cancelled" and run.lease_owner is None
        done = [r for r in db.robots_of_generation(session, run_id, 0) if r.status == "done"]
        assert len(done) >= 3  # what came back before the cancel is kept
        assert not db.claim_run(session, run_id, "another", 60.0)  # and it stays cancelled


def test_a_stopped_coordinator_frees_the_run_at_once_and_it_resumes_identically(
    sqlite_url: str,
) -> None:
    from robofarm.coordinator.errors import CoordinatorStopped

    sessions = _sessions(sqlite_url)
    reference = _new_run(sessions, seed=21)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    run_id = _new_run(sessions, seed=21)
    shutdown = threading.Event()

    class StopAfter:
        """Asks the coordinator to stop (as a server shutting down does) after 5 results."""

        def __init__(self) -> None:
            self._local = LocalDispatcher()
            self.seen = 0

        def run(
            self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
        ) -> Iterator[TaskResult]:
            for result in self._local.run(requests, stop=stop):
                self.seen += 1
                if self.seen == 5:
                    shutdown.set()
                yield result

        def close(self) -> None:
            return None

    dispatcher = StopAfter()
    with pytest.raises(CoordinatorStopped, match=f"run {run_id}: this coordinator was stopped"):
        # A long lease: only releasing it lets the run be taken over at once.
        Coordinator(sessions=sessions, dispatcher=dispatcher, lease_ttl=600, stop=shutdown).run(
            run_id
        )
    assert dispatcher.seen < 4 * 3
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None and run.status == "running" and run.lease_owner is None
        assert [r.id for r in db.claimable_runs(session)] == [run_id]
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    assert _dump(sessions, run_id) == _dump(sessions, reference)
