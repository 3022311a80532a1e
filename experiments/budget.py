"""The learning-budget study (the paper's budget figure): Bayesian optimisation until no further
improvement, on random robots and on an evolutionary run's robots, to see how many
samples learning needs.

The paper learns on 100 random robots and on 100 robots of an evolutionary search, the
latter once from their evolved controller and once from a random one, and plots the
performance relative to each robot's maximum against samples. A study is one job of kind
``budget``: every task learns with at most ``max_samples`` samples and stops after
``patience`` samples in a row without a new best (``LearningSettings.patience``). Tasks
are laid out group by group: first the random robots, then the evolved robots with their
own first sample, then the same robots with a random first sample. Each task's group is
``jobs.config["groups"][idx]``: the schema stays as it was (docs/schema.md).

Like ``robofarm.experiments.posthoc`` this plans and writes rows only; everything random is drawn
here, from the job's seed and the task's place (``coordinator.seeds``), so the same
request plans the same job.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Final, Literal

from sqlalchemy.orm import Session

from robofarm import db, robot
from robofarm.coordinator.config import RunConfig
from robofarm.coordinator.seeds import job_learning_seed, job_task_generator
from robofarm.experiments.posthoc import MAX_SAMPLES, cpu_hours
from robofarm.worker.presets import MAX_TRIAL_SECONDS, PRESETS
from robofarm.worker.stack import current

__all__ = [
    "GROUPS",
    "BudgetPlan",
    "BudgetRequest",
    "create_budget",
    "plan_budget",
]

Group = Literal["random", "evolved-own-first", "evolved-random-first"]
GROUPS: Final[tuple[Group, ...]] = ("random", "evolved-own-first", "evolved-random-first")
"""The study's groups, in the order their tasks come in the job."""
_TERMINAL: Final = ("finished", "failed", "cancelled")


def _whole(name: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name}: must be a whole number in [{low}, {high}], got {value!r}")
    return value


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetRequest:
    """``random`` random robots, and the ``evolved`` best robots of ``from_run``'s last
    population (each twice: own and random first sample); ``max_samples`` and
    ``patience`` bound each task's learning; ``physics``/``duration``/``terrain`` are
    for a study without a run (with a run, the run's are used and these must be None).
    Raises ValueError naming the argument."""

    random: int = 0
    from_run: int | None = None
    evolved: int = 0
    max_samples: int = 300
    patience: int = 50
    seed: int = 0
    name: str | None = None
    physics: str | None = None
    duration: float | None = None
    terrain: str | None = None

    def __post_init__(self) -> None:
        _whole("random", self.random, 0, 100_000)
        _whole("evolved", self.evolved, 0, 100_000)
        _whole("max_samples", self.max_samples, 1, MAX_SAMPLES)
        _whole("patience", self.patience, 1, MAX_SAMPLES)
        _whole("seed", self.seed, 0, 2**63 - 1)
        if self.from_run is not None:
            _whole("from_run", self.from_run, 1, 2**31 - 1)
        if (self.from_run is None) != (self.evolved == 0):
            raise ValueError("evolved: give --from-run R and --evolved N together")
        if self.random == 0 and self.evolved == 0:
            raise ValueError("random: the study needs random robots, evolved ones, or both")
        if self.from_run is not None and (
            self.physics is not None or self.duration is not None or self.terrain is not None
        ):
            raise ValueError("physics: a study of a run simulates that run's physics")
        if self.physics is not None and self.physics not in PRESETS:
            raise ValueError(f"physics: must be one of {', '.join(PRESETS)}, got {self.physics!r}")
        if self.duration is not None and (
            isinstance(self.duration, bool)
            or not isinstance(self.duration, int | float)
            or not 0.0 < self.duration <= MAX_TRIAL_SECONDS
        ):
            rule = f"must be in (0, {MAX_TRIAL_SECONDS:g}] seconds"
            raise ValueError(f"duration: {rule}, got {self.duration!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class BudgetPlan:
    """The job to write: its config (``groups`` per task), every task, and its cost."""

    config: dict[str, Any]
    seed: int
    name: str | None
    tasks: list[db.NewJobTask]
    source_run_id: int | None
    seconds_per_evaluation: float | None
    timed_here: int = 0
    """Trials timed in this process for the rate (no source run to measure it from)."""

    @property
    def evaluations(self) -> int:
        """At most this many: a task that stops early spends fewer."""
        return sum(task.budget for task in self.tasks)

    @property
    def cpu_hours(self) -> float | None:
        return cpu_hours(self.evaluations, self.seconds_per_evaluation)

    def cost_line(self) -> str:
        counts = ", ".join(
            f"{self.config['groups'].count(group)} {group}"
            for group in GROUPS
            if group in self.config["groups"]
        )
        head = (
            f"{len(self.tasks):,} tasks ({counts}) x at most {self.config['max_samples']:,} "
            f"samples = at most {self.evaluations:,} evaluations under "
            f"{self.config['physics']}, {self.config['duration']:g} s"
        )
        if self.seconds_per_evaluation is None:
            return f"{head}; no measured cost (no source run), CPU-hours unknown"
        source = (
            f"{self.timed_here} trial{'s' if self.timed_here != 1 else ''} timed here"
            if self.timed_here
            else "the source run's measured"
        )
        return (
            f"{head}: at most about {self.cpu_hours:,.2f} CPU-hours at {source} "
            f"{self.seconds_per_evaluation:.3f} s per evaluation (the optimiser's own time, "
            "which grows with the samples, not included)"
        )


def _physics(session: Session | None, request: BudgetRequest) -> dict[str, Any]:
    if request.from_run is None or session is None:
        defaults = RunConfig()
        return {
            "physics": request.physics or defaults.physics,
            "terrain": request.terrain or defaults.terrain,
            "duration": float(request.duration or defaults.duration),
        }
    run = db.get_run(session, request.from_run)
    if run is None:
        raise db.NotFoundError(f"from_run: no run {request.from_run}")
    config = RunConfig.model_validate(run.config)
    return {"physics": config.physics, "terrain": config.terrain, "duration": config.duration}


def _evolved(session: Session, run_id: int, count: int) -> tuple[int, list[db.RobotRow]]:
    run = db.get_run(session, run_id)
    assert run is not None  # _physics looked
    if run.generation < 0:
        raise ValueError(f"from_run: run {run_id} has no completed generation yet")
    if run.status not in _TERMINAL:
        raise ValueError(
            f"from_run: run {run_id} is {run.status}; its last generation is not final"
        )
    population = db.population(session, run_id, run.generation)
    if count > len(population):
        raise ValueError(
            f"evolved: run {run_id}'s last population holds {len(population)} robots, not {count}"
        )
    return run.generation, population[:count]


TIMED_TRIALS: Final = 3


def _trial_seconds(genomes: list[str], physics: dict[str, Any]) -> float:
    """Seconds a trial of these robots takes here under ``physics``: with no source run to
    read the rate from, a few of the study's own robots are simulated once each, so the
    cost printed is this machine's, not a guess."""
    from robofarm.worker.presets import get_preset
    from robofarm.worker.simulation import evaluate_genome

    preset = get_preset(physics["physics"]).with_duration(physics["duration"])
    preset = preset.with_terrain(physics["terrain"])
    started = time.perf_counter()
    for genome in genomes:
        evaluate_genome(robot.loads(genome), preset)
    return (time.perf_counter() - started) / len(genomes)


def plan_budget(session: Session | None, request: BudgetRequest) -> BudgetPlan:
    """The budget study of ``request``, read from the database, nothing written; a study
    of random robots only reads nothing (``session`` may be None), so it is planned, and
    its cost refused, before a database is made for it."""
    if request.from_run is not None and session is None:
        raise ValueError("from_run: a study of a run needs the database's session")
    physics = _physics(session, request)
    tasks: list[db.NewJobTask] = []
    groups: list[Group] = []

    def add(group: Group, genome: str, x0: tuple[float, ...] | None, **source: Any) -> None:
        idx = len(tasks)
        tasks.append(
            db.NewJobTask(
                idx=idx,
                genome=genome,
                x0=x0,
                budget=request.max_samples,
                seed=job_learning_seed(request.seed, idx),
                **source,
            )
        )
        groups.append(group)

    for _ in range(request.random):
        drawn = robot.random_genome(
            job_task_generator(request.seed, len(tasks)), robot.RandomGenomeSettings()
        )
        add("random", robot.dumps(drawn), None)
    evolved: list[tuple[db.RobotRow, int]] = []
    if request.from_run is not None and session is not None:
        generation, rows = _evolved(session, request.from_run, request.evolved)
        evolved = [(row, generation) for row in rows]
    for group in GROUPS[1:]:
        for row, generation in evolved:
            x0: tuple[float, ...] | None = row.learned_params
            if group == "evolved-random-first":
                size = len(robot.parameters(robot.loads(row.genome)))
                draw = job_task_generator(request.seed, len(tasks)).random(size)
                x0 = tuple(float(v) for v in draw) if size else None
            add(
                group,
                row.genome,
                x0 or None,
                source_run_id=request.from_run,
                source_robot_id=row.robot_id,
                source_generation=generation,
                fitness_before=row.fitness,
            )
    config = {
        "max_samples": request.max_samples,
        "patience": request.patience,
        **physics,
        "groups": list(groups),
        "runs": [] if request.from_run is None else [request.from_run],
    }
    rate: float | None = None
    timed = 0
    if request.from_run is not None and session is not None:
        rate = db.seconds_per_evaluation(session, [request.from_run])
    elif tasks:
        sample = [task.genome for task in tasks[:TIMED_TRIALS]]
        rate, timed = _trial_seconds(sample, physics), len(sample)
    return BudgetPlan(
        config=config,
        seed=request.seed,
        name=request.name,
        tasks=tasks,
        source_run_id=request.from_run,
        seconds_per_evaluation=rate,
        timed_here=timed,
    )


def create_budget(sessions: db.SessionFactory, plan: BudgetPlan) -> int:
    """Write the planned job and every task in one transaction; its id."""
    with sessions() as session:
        job_id = db.create_job(
            session,
            kind="budget",
            config=plan.config,
            seed=plan.seed,
            tasks=plan.tasks,
            name=plan.name,
            source_run_id=plan.source_run_id,
            stack=current().as_dict(),
        )
        session.commit()
    return job_id
