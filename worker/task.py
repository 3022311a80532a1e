"""The unit of work a farm runs: one robot, from genome JSON to fitness and samples.

Requests and results are plain frozen dataclasses of JSON-safe values, so they cross Ray's
object store and land in the database unchanged. A worker holds no state and never touches
the database. Our own errors (a genome that does not develop, bad settings) come back as a
flagged failed result: retrying them would fail again. Anything else is left to surface
through Ray, which retries tasks whose worker process or node died.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from robofarm import robot
from robofarm.worker.learnable import learn_built
from robofarm.worker.learning import LearningSettings
from robofarm.worker.presets import get_preset
from robofarm.worker.simulation import simulator_for
from robofarm.worker.stack import OtherPhysicsError, current, current_fingerprint


@dataclass(frozen=True, slots=True)
class TaskRequest:
    robot_id: int
    genome: str
    physics: str
    duration: float
    learning_budget: int
    seed: int
    terrain: str = "rough"
    x0: tuple[float, ...] | None = None
    """The first sample's controller parameters, in place of the genome's own: a post-hoc
    job continues from a robot's learned ones. None (every run's robots) keeps the
    genome's; the vector must have the genome's length and lie in [0, 1]."""
    patience: int | None = None
    """Stop learning after this many samples in a row without a new best (a budget
    study: ``learning_budget`` is then the most samples). None spends the whole budget."""
    fingerprint: str | None = None
    """The physics fingerprint of the run or job (``worker.stack``): a node with another
    refuses the task (``OtherPhysicsError``) rather than simulate other physics. None (runs
    recorded before stacks were) is simulated anywhere, as it was."""


@dataclass(frozen=True, slots=True)
class TaskResult:
    robot_id: int
    fitness: float
    learned_params: tuple[float, ...]
    evaluations: int
    unstable_samples: int
    samples: tuple[tuple[tuple[float, ...], float], ...]
    simulation_seconds: float
    optimizer_seconds: float
    wall_seconds: float
    node: str
    failed: bool = False
    error: str | None = None
    sample_zeroed_by: tuple[str | None, ...] = ()
    fingerprint: str | None = None
    """The physics fingerprint of the node that produced this result."""


def unsimulated_result(
    request: TaskRequest, *, wall_seconds: float = 0.0, error: str | None = None
) -> TaskResult:
    """Fitness 0 without a simulation or samples, the budget still counted: the base of
    ``hingeless_result``, or (with ``error``) a robot that could not be evaluated, flagged
    as failed (its genome may not even parse, so it has no parameters to record)."""
    return TaskResult(
        robot_id=request.robot_id,
        fitness=0.0,
        learned_params=(),
        evaluations=request.learning_budget,
        unstable_samples=0,
        samples=(),
        simulation_seconds=0.0,
        optimizer_seconds=0.0,
        wall_seconds=wall_seconds,
        node=socket.gethostname(),
        failed=error is not None,
        error=error,
        fingerprint=current_fingerprint(),
    )


def hingeless_result(
    request: TaskRequest, params: tuple[float, ...], *, wall_seconds: float = 0.0
) -> TaskResult:
    """A robot without a built hinge: nothing can move, so it is not simulated, and its
    fitness is 0. The paper charges it the whole learning budget all the same (its budget
    counts every offspring alike), so the result holds that many samples, each the
    genome's own ``params`` (nothing is learned) at fitness 0: the database's samples then
    count exactly the evaluations charged, and the best sample's params are the learned
    ones, as for any robot. ``params`` is empty for a genome without hinges; a genome
    whose hinges were all left unbuilt keeps its full vector."""
    budget = request.learning_budget
    if request.patience is not None:  # what learning would stop at: nothing ever improves
        budget = min(budget, request.patience + 1)
    return replace(
        unsimulated_result(request, wall_seconds=wall_seconds),
        evaluations=budget,
        learned_params=params,
        samples=((params, 0.0),) * budget,
        sample_zeroed_by=(None,) * budget,
    )


def failed_result(request: TaskRequest, error: str, wall_seconds: float = 0.0) -> TaskResult:
    return unsimulated_result(request, wall_seconds=wall_seconds, error=error)


def check_physics(request: TaskRequest) -> None:
    """Refuse a task whose run asks for other physics than this node's: raise
    ``OtherPhysicsError`` naming both, before anything is simulated."""
    here = current_fingerprint()
    if request.fingerprint is not None and request.fingerprint != here:
        mine = current(native_filter=False).physics_parts()
        parts = ", ".join(f"{name} {version}" for name, version in mine.items())
        raise OtherPhysicsError(
            f"robot {request.robot_id}: its run's physics is {request.fingerprint}, this "
            f"node's ({socket.gethostname()}) is {here} ({parts}); refused"
        )


class TaskStopped(Exception):
    """The task was asked to stop (``run_task``'s ``should_stop``): its result is not wanted."""


def run_task(request: TaskRequest, *, should_stop: Callable[[], bool] | None = None) -> TaskResult:
    """Evaluate ``request``'s robot: develop it, learn its controller, the best found.

    ``should_stop`` is asked before each simulation; once it answers True the task raises
    ``TaskStopped``, within one simulation of being asked, however long the robot's
    learning would still take. That is how a farm stops a robot nobody waits for any more
    (``coordinator.stops``)."""
    check_physics(request)
    if should_stop is not None and should_stop():
        raise TaskStopped(f"robot {request.robot_id}: stopped before it started")
    started = time.perf_counter()
    try:
        genome = robot.loads(request.genome)
        if request.x0 is not None:
            genome = robot.with_parameters(genome, request.x0)
        preset = get_preset(request.physics).with_duration(request.duration)
        preset = preset.with_terrain(request.terrain)
        settings = LearningSettings(budget=request.learning_budget, patience=request.patience)
        body = robot.develop(genome)
    except ValueError as error:  # GenomeError is a ValueError
        return failed_result(request, str(error), time.perf_counter() - started)
    x0 = robot.parameters(genome)
    if body.hinge_count == 0:
        return hingeless_result(request, x0, wall_seconds=time.perf_counter() - started)
    sim = simulator_for(body, preset)
    unstable = 0
    zeroed: list[str | None] = []

    def objective(params: object) -> float:
        nonlocal unstable
        if should_stop is not None and should_stop():
            raise TaskStopped(f"robot {request.robot_id}: stopped after {len(zeroed)} samples")
        outcome = sim.evaluate(params)  # type: ignore[arg-type]
        unstable += outcome.unstable
        zeroed.append(outcome.zeroed_by)
        return outcome.fitness

    result = learn_built(objective, x0, robot=sim.robot, settings=settings, seed=request.seed)
    return TaskResult(
        robot_id=request.robot_id,
        fitness=result.best_fitness,
        learned_params=result.best_params,
        evaluations=len(result.samples),
        unstable_samples=unstable,
        samples=tuple((s.params, s.fitness) for s in result.samples),
        simulation_seconds=result.simulation_seconds,
        optimizer_seconds=result.optimizer_seconds,
        wall_seconds=time.perf_counter() - started,
        node=socket.gethostname(),
        sample_zeroed_by=tuple(zeroed) if len(zeroed) == len(result.samples) else (),
        fingerprint=current_fingerprint(),
    )
