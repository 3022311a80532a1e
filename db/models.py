"""The schema: one database holds many runs, each with its robots, samples and generations.

Typed declarative models (SQLAlchemy 2). Types are chosen to be portable: ``BigInteger``
for seeds and evaluation counters, ``Double`` for every float (8 bytes on both databases,
so fitness values round-trip bit for bit and two runs with one seed dump equal), ``JSON``
for parameter vectors and (``JSONB`` on PostgreSQL, for ``config @> ...`` queries) for the
run config. Genomes are ``Text`` holding the exact JSON the coordinator produced, because
resuming and comparing runs relies on that text, not on a re-serialisation of it.

The Alembic revisions (``db/migrations/versions``) together create exactly this metadata;
``tests/db`` checks that ``compare_metadata`` finds no difference, so a change here needs a
new revision.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    CheckConstraint,
    Double,
    ForeignKey,
    ForeignKeyConstraint,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from robofarm.db.tables import (
    JOB_KINDS,
    JOB_STATUSES,
    JOB_TASK_STATUSES,
    METADATA,
    ROBOT_STATUSES,
    RUN_STATUSES,
    TERMINAL_RUN_STATUSES,
    ConfigJSON,
    generation_stats,
    runs,
)
from robofarm.db.tables import in_list as _in
from robofarm.db.types import UTCDateTime, utcnow

__all__ = [
    "JOB_KINDS",
    "JOB_STATUSES",
    "JOB_TASK_STATUSES",
    "ROBOT_STATUSES",
    "RUN_STATUSES",
    "TERMINAL_RUN_STATUSES",
    "Base",
    "GenerationStat",
    "Job",
    "JobSample",
    "JobTask",
    "PopulationMember",
    "Robot",
    "Run",
    "Sample",
    "Study",
]


class Base(DeclarativeBase):
    metadata = METADATA


class Run(Base):
    """One evolutionary run. ``generation`` is the last *completed* generation (-1: none),
    ``evaluations`` the function evaluations spent so far; both advance together in
    ``write_generation`` so a resumed run knows exactly where to carry on. Its columns are
    ``db.tables.runs``'."""

    __table__ = runs

    id: Mapped[int]
    name: Mapped[str | None]
    config: Mapped[dict[str, Any]]
    seed: Mapped[int]
    status: Mapped[str]
    created_at: Mapped[datetime]
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
    updated_at: Mapped[datetime]
    lease_owner: Mapped[str | None]
    lease_expires_at: Mapped[datetime | None]
    generation: Mapped[int]
    evaluations: Mapped[int]
    error: Mapped[str | None]
    study_id: Mapped[int | None]
    condition: Mapped[str | None]
    stack: Mapped[dict[str, Any] | None]
    fingerprint: Mapped[str | None]
    waiting: Mapped[str | None]


class Study(Base):
    """A named design of runs: a base config, factors with their levels, seeds; each
    combination of levels is a condition, each condition runs once per seed. ``design`` is
    the validated design (``robofarm.experiments.design.StudyDesign.to_json``), so that the study
    can be
    shown and reported from the database alone."""

    __tablename__ = "studies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(200))
    design: Mapped[dict[str, Any]] = mapped_column(ConfigJSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Robot(Base):
    """One robot of a run. ``robot_id`` is assigned by the coordinator (deterministic from
    the run's seed and history), never by the database, so a resumed or repeated run
    produces the same ids."""

    __tablename__ = "robots"
    __table_args__ = (
        CheckConstraint(f"status IN ({_in(ROBOT_STATUSES)})", name="status"),
        Index(None, "run_id", "generation"),
        Index(None, "run_id", "status"),
        Index(None, "run_id", "fitness"),
    )

    run_id: Mapped[int] = mapped_column(
        Integer, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    robot_id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    parent_id: Mapped[int | None] = mapped_column(Integer)
    generation: Mapped[int] = mapped_column(Integer)
    genome: Mapped[str] = mapped_column(Text)
    status: Mapped[str] = mapped_column(String(16), default="pending", server_default="pending")
    fitness: Mapped[float | None] = mapped_column(Double)
    learned_params: Mapped[list[float] | None] = mapped_column(JSON(none_as_null=True))
    evaluations: Mapped[int | None] = mapped_column(Integer)
    unstable_samples: Mapped[int] = mapped_column(Integer, default=0, server_default=text("0"))
    error: Mapped[str | None] = mapped_column(Text)
    simulation_seconds: Mapped[float | None] = mapped_column(Double)
    optimizer_seconds: Mapped[float | None] = mapped_column(Double)
    wall_seconds: Mapped[float | None] = mapped_column(Double)
    node: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    fingerprint: Mapped[str | None] = mapped_column(String(32))
    """The physics fingerprint of the node that evaluated it (null before revision 0005)."""


class PopulationMember(Base):
    """Membership of a generation's population after survivor selection (generation 0:
    the initial population); ``rank`` 0 is the best."""

    __tablename__ = "population"
    __table_args__ = (
        ForeignKeyConstraint(
            ["run_id", "robot_id"], ["robots.run_id", "robots.robot_id"], ondelete="CASCADE"
        ),
        UniqueConstraint("run_id", "generation", "rank"),
        # The primary key serves lookups by (run_id, generation); this one serves the
        # cascade from robots and "in which generations did robot X survive".
        Index(None, "run_id", "robot_id"),
    )

    run_id: Mapped[int] = mapped_column(Integer, primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    robot_id: Mapped[int] = mapped_column(Integer, primary_key=True)
    rank: Mapped[int] = mapped_column(Integer)


class GenerationStat(Base):
    """Fitness statistics of one generation's population. ``diversity`` (zss, unit-cost
    Zhang-Shasha) and ``diversity_paper`` (the paper's top-down tree edit distance, the one
    its figures report) are filled later, off the coordinator's critical path. Its columns
    are ``db.tables.generation_stats``'."""

    __table__ = generation_stats

    run_id: Mapped[int]
    generation: Mapped[int]
    best: Mapped[float]
    mean: Mapped[float]
    std: Mapped[float]
    best_so_far: Mapped[float]
    diversity: Mapped[float | None]
    diversity_paper: Mapped[float | None]
    evaluations: Mapped[int]
    wall_seconds: Mapped[float]
    created_at: Mapped[datetime]


class Sample(Base):
    """Every learning sample of every robot: ``idx`` is its position in the learning loop,
    so ``ORDER BY idx`` is the robot's learning curve. ``zeroed_by`` names the fitness rule
    that set a sample's fitness to 0 (``fall``, ``outliers``, ``unstable``), null when none
    did, so that a zero can be told apart from a robot that did not move."""

    __tablename__ = "samples"
    __table_args__ = (
        ForeignKeyConstraint(
            ["run_id", "robot_id"], ["robots.run_id", "robots.robot_id"], ondelete="CASCADE"
        ),
    )

    run_id: Mapped[int] = mapped_column(Integer, primary_key=True)
    robot_id: Mapped[int] = mapped_column(Integer, primary_key=True)
    idx: Mapped[int] = mapped_column(Integer, primary_key=True)
    params: Mapped[list[float]] = mapped_column(JSON)
    fitness: Mapped[float] = mapped_column(Double)
    zeroed_by: Mapped[str | None] = mapped_column(String(16))


class Job(Base):
    """A batch of robot learning tasks beside the runs (revision 0004): its own config and
    seed, driven under a lease like a run (the same columns and rules), its robots taken
    from runs (``source_*``) but written only to ``job_tasks``, so a run's rows never
    change. ``kind`` says what the batch is for (``posthoc``: more learning for one
    generation's population)."""

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint(f"status IN ({_in(JOB_STATUSES)})", name="status"),
        Index(None, "status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    kind: Mapped[str] = mapped_column(String(32))
    name: Mapped[str | None] = mapped_column(String(200))
    config: Mapped[dict[str, Any]] = mapped_column(ConfigJSON)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16), default="queued", server_default="queued")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)
    lease_owner: Mapped[str | None] = mapped_column(String(200))
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    error: Mapped[str | None] = mapped_column(Text)
    # Not foreign keys, as runs.study_id: a job's results outlive the runs it read.
    source_run_id: Mapped[int | None] = mapped_column(Integer)
    source_study_id: Mapped[int | None] = mapped_column(Integer)
    stack: Mapped[dict[str, Any] | None] = mapped_column(ConfigJSON)
    fingerprint: Mapped[str | None] = mapped_column(String(32))
    waiting: Mapped[str | None] = mapped_column(Text)


class JobTask(Base):
    """One robot's learning task of a job: (genome, x0 or none, budget, seed, the robot it
    came from, and the generation whose population it was in), fixed when the job is
    made, and its result once back. ``idx`` is the
    task's place in the job, from which (with the job's seed) its seed was derived."""

    __tablename__ = "job_tasks"
    __table_args__ = (
        CheckConstraint(f"status IN ({_in(JOB_TASK_STATUSES)})", name="status"),
        Index(None, "job_id", "status"),
        Index(None, "source_run_id", "source_robot_id"),
    )

    job_id: Mapped[int] = mapped_column(
        Integer, ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True
    )
    idx: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    source_run_id: Mapped[int | None] = mapped_column(Integer)
    source_robot_id: Mapped[int | None] = mapped_column(Integer)
    source_generation: Mapped[int | None] = mapped_column(Integer)
    genome: Mapped[str] = mapped_column(Text)
    x0: Mapped[list[float] | None] = mapped_column(JSON(none_as_null=True))
    budget: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    fitness_before: Mapped[float | None] = mapped_column(Double)
    status: Mapped[str] = mapped_column(String(16), default="pending", server_default="pending")
    fitness: Mapped[float | None] = mapped_column(Double)
    learned_params: Mapped[list[float] | None] = mapped_column(JSON(none_as_null=True))
    evaluations: Mapped[int | None] = mapped_column(Integer)
    unstable_samples: Mapped[int] = mapped_column(Integer, default=0, server_default=text("0"))
    error: Mapped[str | None] = mapped_column(Text)
    simulation_seconds: Mapped[float | None] = mapped_column(Double)
    optimizer_seconds: Mapped[float | None] = mapped_column(Double)
    wall_seconds: Mapped[float | None] = mapped_column(Double)
    node: Mapped[str | None] = mapped_column(String(255))
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    fingerprint: Mapped[str | None] = mapped_column(String(32))


class JobSample(Base):
    """Every learning sample of a job's task, as ``samples`` is for a run's robot."""

    __tablename__ = "job_samples"
    __table_args__ = (
        ForeignKeyConstraint(
            ["job_id", "task_idx"], ["job_tasks.job_id", "job_tasks.idx"], ondelete="CASCADE"
        ),
    )

    job_id: Mapped[int] = mapped_column(Integer, primary_key=True)
    task_idx: Mapped[int] = mapped_column(Integer, primary_key=True)
    idx: Mapped[int] = mapped_column(Integer, primary_key=True)
    params: Mapped[list[float]] = mapped_column(JSON)
    fitness: Mapped[float] = mapped_column(Double)
    zeroed_by: Mapped[str | None] = mapped_column(String(16))
