"""A real local Ray cluster: same database whatever the number of workers."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from robofarm import db, robot
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher, RayDispatcher
from robofarm.coordinator.runner import Coordinator
from robofarm.worker.task import TaskRequest, TaskResult, run_task
from tests.conftest import TINY
from tests.coordinator.run_helpers import dumped_run

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def test_one_or_two_ray_workers_give_the_database_of_a_serial_run(tmp_path) -> None:  # type: ignore[no-untyped-def]
    reference = dumped_run(
        f"sqlite:///{tmp_path / 'serial.sqlite'}", LocalDispatcher(), seed=9, robots=6
    )
    for cpus in (1, 2):
        dispatcher = RayDispatcher(num_cpus=cpus)
        try:
            import ray

            assert ray.cluster_resources()["CPU"] == cpus
            dump = dumped_run(
                f"sqlite:///{tmp_path / f'ray{cpus}.sqlite'}", dispatcher, seed=9, robots=6
            )
        finally:
            dispatcher.close()
        assert dump == reference
        counts = dispatcher.spare_counts
        if cpus == 2:  # each generation's last robot left a CPU to a guess of the next
            assert counts.started >= 1
            assert counts.adopted + counts.discarded == counts.started
        else:
            assert counts.started == 0


def _task(robot_id: int, seed: int) -> TaskRequest:
    genome = robot.dumps(robot.random_genome(np.random.default_rng(robot_id)))
    return TaskRequest(
        robot_id=robot_id, genome=genome, physics="fast", duration=0.5, learning_budget=2, seed=seed
    )


def _once(guesses: list[TaskRequest]) -> Callable[[int], list[TaskRequest]]:
    """Guesses as a ``Speculator`` makes them: each robot once, whatever is asked after."""
    left = list(guesses)

    def spare(count: int) -> list[TaskRequest]:
        given, left[:] = left[:count], left[count:]
        return given

    return spare


def _same(a: TaskResult, b: TaskResult) -> bool:
    return (a.robot_id, a.fitness, a.learned_params, a.samples) == (
        b.robot_id,
        b.fitness,
        b.learned_params,
        b.samples,
    )


def test_a_guess_is_handed_over_only_for_an_equal_request() -> None:
    own, guess = _task(1, seed=1), _task(2, seed=2)
    dispatcher = RayDispatcher(num_cpus=2)
    try:
        offered: list[int] = []

        def spare(count: int) -> list[TaskRequest]:
            offered.append(count)
            return [guess] if len(offered) == 1 else []

        first = list(dispatcher.run([own], spare=spare))
        assert [r.robot_id for r in first] == [1]
        assert offered and offered[0] == 1  # the one CPU the single robot left free
        assert dispatcher.spare_counts.started == 1
        second = list(dispatcher.run([guess]))  # the guess, running or done, is taken over
        assert len(second) == 1 and _same(second[0], run_task(guess))
        assert dispatcher.spare_counts.adopted == 1

        list(dispatcher.run([own], spare=_once([guess])))
        other = _task(2, seed=3)  # the same robot with other seeds: not the guess
        third = list(dispatcher.run([other]))
        assert len(third) == 1 and _same(third[0], run_task(other))
        counts = dispatcher.spare_counts
        assert (counts.started, counts.adopted, counts.discarded) == (2, 1, 1)
        import ray

        deadline = time.monotonic() + 30
        while ray.available_resources().get("CPU", 0.0) < 2.0:  # nothing left running
            assert time.monotonic() < deadline, "a discarded guess kept its CPU"
            time.sleep(0.05)
    finally:
        dispatcher.close()


def test_task_errors_become_failed_robots_not_retries() -> None:
    dispatcher = RayDispatcher(num_cpus=1)
    try:
        good = TaskRequest(
            robot_id=1,
            genome='{"format": "robofarm.genome/1", "core": {}}',
            physics="fast",
            duration=1.0,
            learning_budget=3,
            seed=1,
        )
        ours = TaskRequest(
            robot_id=2, genome="{broken", physics="fast", duration=1.0, learning_budget=3, seed=1
        )
        crash = TaskRequest(
            robot_id=3,
            genome=None,
            physics="fast",
            duration=1.0,  # type: ignore[arg-type]
            learning_budget=3,
            seed=1,
        )
        results = {r.robot_id: r for r in dispatcher.run([good, ours, crash])}
    finally:
        dispatcher.close()
    assert not results[1].failed and results[1].fitness == 0.0 and results[1].evaluations == 3
    assert results[2].failed and "not valid JSON" in (results[2].error or "")
    assert results[3].failed and "TypeError" in (results[3].error or "")
    assert results[3].evaluations == 3  # its budget still counts


def test_cancelling_a_run_cancels_its_ray_tasks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import threading
    import time

    import ray

    from robofarm.coordinator.errors import RunCancelled

    engine = db.make_engine(f"sqlite:///{tmp_path / 'cancel.sqlite'}")
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(
        preset="quick", overrides={**TINY, "duration": 30.0, "learning_budget": 12}
    )
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=3)
        session.commit()
    dispatcher = RayDispatcher(num_cpus=2)
    outcome: list[BaseException] = []

    def drive() -> None:
        try:
            # The run's own robots only: the bound below is theirs (a guess is stopped the
            # same way, test_a_guess_gives_its_cpu_to_another_runs_robot_at_once).
            Coordinator(
                sessions=sessions, dispatcher=dispatcher, lease_ttl=0.9, speculate=False
            ).run(run_id)
        except RunCancelled as error:
            outcome.append(error)

    try:
        thread = threading.Thread(target=drive)
        thread.start()
        deadline = time.monotonic() + 120
        # Ray leaves a resource out of available_resources() once none of it is free.
        while ray.available_resources().get("CPU", 0.0) > 0.0:  # wait until both CPUs work
            assert time.monotonic() < deadline, "the run never occupied the farm"
            time.sleep(0.05)
        with sessions() as session:
            db.set_run_status(session, run_id, "cancelled")
            session.commit()
        cancelled_at = time.monotonic()
        thread.join(timeout=30)
        assert not thread.is_alive() and outcome, "the coordinator did not stop"
        while ray.available_resources().get("CPU", 0.0) < 2.0:  # the tasks were cancelled
            assert time.monotonic() - cancelled_at < 10, "tasks kept running after cancel"
            time.sleep(0.05)
        # Each robot takes 12 x ~0.8 s on a quiet machine; a farm freed in well under that was
        # stopped, not drained: the lease's loss seen (0.3 s), the board's next poll (0.5 s)
        # and the simulation under way (coordinator.stops), slower on a loaded machine.
        assert time.monotonic() - cancelled_at < 6.0
    finally:
        dispatcher.close()
        engine.dispose()


def test_a_guess_gives_its_cpu_to_another_runs_robot_at_once() -> None:
    import threading

    import ray

    first = RayDispatcher(num_cpus=2)
    other = first.sibling()
    try:
        own = replace(_task(1, seed=1), duration=120.0)  # keeps the first run's loop going: a
        # guess gives way only while its run's dispatcher loops (between its calls it holds on)
        guess = replace(_task(2, seed=2), duration=300.0)  # would hold its CPU for minutes
        results: list[TaskResult] = []
        runner = threading.Thread(
            target=lambda: results.extend(first.run([own], spare=_once([guess])))
        )
        runner.start()
        deadline = time.monotonic() + 60
        while first.spare_counts.started == 0 or ray.available_resources().get("CPU", 0.0) > 0.0:
            assert time.monotonic() < deadline, "the guess never started"
            time.sleep(0.05)
        started = time.monotonic()
        theirs = list(other.run([_task(3, seed=3)]))  # needs the guess's CPU
        assert len(theirs) == 1 and theirs[0].error is None
        assert time.monotonic() - started < 30  # not the guess's 300 s
        assert first.spare_counts.discarded >= 1
        runner.join(timeout=60)
        assert [r.robot_id for r in results] == [1]
    finally:
        other.close()
        first.close()
