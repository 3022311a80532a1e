"""Post-hoc learning (the paper's Table 1): every robot of one generation's
population gets more Bayesian optimisation, starting from its own learned parameters.

This module plans the job from the database and writes it: rows only, no Ray, no MuJoCo,
so ``robofarm posthoc --queue-only`` and ``POST /jobs`` answer at once and a coordinator
drives the job later. The plan also says what the job will cost before it is paid: its
evaluations and the CPU-hours they take at the source runs' own measured seconds per
evaluation (under the physics the job runs, which is theirs).

Each task's seed derives from the job's seed and the task's place in the job
(``coordinator.seeds.job_learning_seed``), its place from the order of the source runs
and each population's rank: never from ids the database assigns or from arrival order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

from sqlalchemy.orm import Session

from robofarm import db
from robofarm.coordinator.config import RunConfig
from robofarm.coordinator.seeds import job_learning_seed
from robofarm.worker.stack import current

__all__ = [
    "MAX_SAMPLES",
    "YES_ABOVE_CPU_HOURS",
    "YES_ABOVE_EVALUATIONS",
    "PosthocPlan",
    "PosthocRequest",
    "cpu_hours",
    "create_posthoc",
    "needs_yes",
    "plan_posthoc",
    "write_posthoc",
]

MAX_SAMPLES: Final = 100_000
YES_ABOVE_CPU_HOURS: Final = 1.0
"""A job projected to cost more CPU-hours than this needs ``--yes`` (the paper's post-hoc
phase over its 24 evolution-only runs is 2.4 M evaluations, hundreds of CPU-hours)."""
YES_ABOVE_EVALUATIONS: Final = 100_000
"""Where no cost was measured (source robots without timings), this many evaluations."""
_TERMINAL_FOR_LAST: Final = ("finished", "failed", "cancelled")


def cpu_hours(evaluations: int, seconds_per_evaluation: float | None) -> float | None:
    """What ``evaluations`` cost at a measured rate (None: nothing measured). Every job's
    cost (post-hoc, budget study) is worked out here, so all refuse alike."""
    if seconds_per_evaluation is None:
        return None
    return evaluations * seconds_per_evaluation / 3600


def needs_yes(evaluations: int, hours: float | None) -> bool:
    """Whether a job of ``evaluations`` costing ``hours`` CPU-hours (None: unknown) is
    above the threshold a user must confirm with ``--yes``."""
    if hours is None:
        return evaluations > YES_ABOVE_EVALUATIONS
    return hours > YES_ABOVE_CPU_HOURS


@dataclass(frozen=True, slots=True, kw_only=True)
class PosthocRequest:
    """What to learn on: ``runs`` (ids) or a ``study``'s runs, one of them; the population
    of ``generation`` (None: each run's last); ``samples`` evaluations per robot, x0
    included; the job's ``seed``. Raises ValueError naming the argument."""

    runs: tuple[int, ...] = ()
    study: int | None = None
    generation: int | None = None
    samples: int = 500
    seed: int = 0
    name: str | None = None

    def __post_init__(self) -> None:
        if bool(self.runs) == (self.study is not None):
            raise ValueError("runs: give run ids or a study, one of them")
        for name, value, low, high in (
            ("samples", self.samples, 1, MAX_SAMPLES),
            ("seed", self.seed, 0, 2**63 - 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(
                    f"{name}: must be a whole number in [{low}, {high}], got {value!r}"
                )
        if self.generation is not None and (
            isinstance(self.generation, bool)
            or not isinstance(self.generation, int)
            or self.generation < 0
        ):
            raise ValueError(
                f"generation: must be 'last' or a whole number >= 0, got {self.generation!r}"
            )
        for run in self.runs:
            if isinstance(run, bool) or not isinstance(run, int) or run < 1:
                raise ValueError(f"runs: every id must be a whole number >= 1, got {run!r}")
        if self.study is not None and (isinstance(self.study, bool) or self.study < 1):
            raise ValueError(f"study: must be a whole number >= 1, got {self.study!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class PosthocPlan:
    """The job to write: its config, every task, and what it will cost."""

    config: dict[str, Any]
    seed: int
    name: str | None
    tasks: list[db.NewJobTask]
    run_ids: tuple[int, ...]
    study: int | None
    seconds_per_evaluation: float | None

    @property
    def evaluations(self) -> int:
        return sum(task.budget for task in self.tasks)

    @property
    def cpu_hours(self) -> float | None:
        return cpu_hours(self.evaluations, self.seconds_per_evaluation)

    @property
    def needs_yes(self) -> bool:
        """Whether the cost is above the threshold a user must confirm."""
        return needs_yes(self.evaluations, self.cpu_hours)

    def cost_line(self) -> str:
        """One line: the evaluations, and the CPU-hours at the measured rate."""
        robots, runs = len(self.tasks), len(self.run_ids)
        head = (
            f"{robots:,} robots of {runs} run{'s' if runs != 1 else ''} x "
            f"{self.config['samples']:,} samples = {self.evaluations:,} evaluations "
            f"under {self.config['physics']}"
        )
        if self.seconds_per_evaluation is None:
            return f"{head}; no measured cost in the source runs, CPU-hours unknown"
        return (
            f"{head}: about {self.cpu_hours:,.2f} CPU-hours at the source runs' measured "
            f"{self.seconds_per_evaluation:.3f} s per evaluation (more samples cost the "
            "optimiser more per sample, so take it as a lower bound)"
        )


def _source_runs(session: Session, request: PosthocRequest) -> list[db.RunRow]:
    if request.study is not None:
        if db.get_study(session, request.study) is None:
            raise db.NotFoundError(f"study: no study {request.study}")
        runs = db.list_runs(session, study_id=request.study)
        if not runs:
            raise ValueError(f"study: study {request.study} has no runs")
        return runs
    found = []
    for run_id in sorted(set(request.runs)):
        run = db.get_run(session, run_id)
        if run is None:
            raise db.NotFoundError(f"runs: no run {run_id}")
        found.append(run)
    return found


def _generation(run: db.RunRow, wanted: int | None) -> int:
    if run.generation < 0:
        raise ValueError(f"runs: run {run.id} has no completed generation yet")
    if wanted is None:
        if run.status not in _TERMINAL_FOR_LAST:
            raise ValueError(
                f"generation: run {run.id} is {run.status}, so its last generation is not "
                "final yet; give a generation number"
            )
        return run.generation
    if wanted > run.generation:
        raise ValueError(
            f"generation: run {run.id} has no generation {wanted} (its last is {run.generation})"
        )
    return wanted


def _physics(runs: Sequence[db.RunRow]) -> dict[str, Any]:
    """The physics the job runs: its source runs', which must agree."""
    seen: dict[str, Any] | None = None
    for run in runs:
        config = RunConfig.model_validate(run.config)
        physics = {
            "physics": config.physics,
            "terrain": config.terrain,
            "duration": config.duration,
        }
        if seen is not None and physics != seen:
            raise ValueError(
                f"runs: run {run.id} simulates {physics}, another {seen}; make one job per physics"
            )
        seen = physics
    assert seen is not None
    return seen


def plan_posthoc(session: Session, request: PosthocRequest) -> PosthocPlan:
    """The post-hoc job of ``request``, read from the database, nothing written."""
    runs = _source_runs(session, request)
    physics = _physics(runs)
    tasks: list[db.NewJobTask] = []
    for run in runs:
        generation = _generation(run, request.generation)
        for row in db.population(session, run.id, generation):
            idx = len(tasks)
            tasks.append(
                db.NewJobTask(
                    idx=idx,
                    genome=row.genome,
                    x0=row.learned_params,
                    budget=request.samples,
                    seed=job_learning_seed(request.seed, idx),
                    source_run_id=run.id,
                    source_robot_id=row.robot_id,
                    source_generation=generation,
                    fitness_before=row.fitness,
                )
            )
    if not tasks:
        raise ValueError("generation: the chosen populations hold no robots")
    run_ids = tuple(run.id for run in runs)
    config = {
        "samples": request.samples,
        "generation": "last" if request.generation is None else request.generation,
        **physics,
        "runs": list(run_ids),
    }
    return PosthocPlan(
        config=config,
        seed=request.seed,
        name=request.name,
        tasks=tasks,
        run_ids=run_ids,
        study=request.study,
        seconds_per_evaluation=db.seconds_per_evaluation(session, run_ids),
    )


def write_posthoc(session: Session, plan: PosthocPlan) -> int:
    """Insert the planned job and every task in the caller's transaction; its id."""
    single = plan.study is None and len(plan.run_ids) == 1
    return db.create_job(
        session,
        kind="posthoc",
        config=plan.config,
        seed=plan.seed,
        tasks=plan.tasks,
        name=plan.name,
        source_run_id=plan.run_ids[0] if single else None,
        source_study_id=plan.study,
        stack=current().as_dict(),
    )


def create_posthoc(sessions: db.SessionFactory, plan: PosthocPlan) -> int:
    """Write the planned job and every task in one transaction; its id."""
    with sessions() as session:
        job_id = write_posthoc(session, plan)
        session.commit()
    return job_id
