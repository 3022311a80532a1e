"""Plain frozen snapshots going in and out of the query functions.

Callers never hold ORM objects: a snapshot stays valid after its session is closed, can be
passed between threads, and cannot be mutated by accident into a write. Field names match
the columns of ``db.models`` one to one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

__all__ = [
    "GenerationStats",
    "GenerationStatsRow",
    "NewRobot",
    "RobotResult",
    "RobotRow",
    "RobotSummary",
    "RunRow",
    "SampleRow",
    "StudyRow",
]


@dataclass(frozen=True, slots=True)
class RunRow:
    id: int
    name: str | None
    config: dict[str, Any]
    seed: int
    status: str
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    generation: int
    """Last completed generation; -1 before generation 0 is written."""
    evaluations: int
    lease_owner: str | None
    lease_expires_at: datetime | None
    error: str | None
    study_id: int | None = None
    """The study the run belongs to (None: a run made on its own)."""
    condition: str | None = None
    """Its study's condition, the factor levels it runs (``learning_budget=30, ...``)."""
    stack: dict[str, Any] | None = None
    """The software recorded at creation (``worker.stack.Stack.as_dict``); None: unknown."""
    fingerprint: str | None = None
    waiting: str | None = None
    """Why it makes no progress now, in one line (no node has its physics); None otherwise."""


@dataclass(frozen=True, slots=True)
class RobotRow:
    run_id: int
    robot_id: int
    parent_id: int | None
    generation: int
    genome: str
    """The genome JSON exactly as given to ``add_robots``."""
    status: str
    fitness: float | None
    learned_params: tuple[float, ...] | None
    evaluations: int | None
    unstable_samples: int
    error: str | None
    simulation_seconds: float | None
    optimizer_seconds: float | None
    wall_seconds: float | None
    node: str | None
    created_at: datetime
    finished_at: datetime | None
    fingerprint: str | None = None
    """The physics fingerprint of the node that evaluated it; None: unknown."""


@dataclass(frozen=True, slots=True)
class RobotSummary:
    """A robot without its genome, parameters and timings: what a listing of many robots
    or a lineage needs, small enough to fetch by the thousand."""

    robot_id: int
    parent_id: int | None
    generation: int
    status: str
    fitness: float | None
    evaluations: int | None


@dataclass(frozen=True, slots=True)
class SampleRow:
    idx: int
    params: tuple[float, ...]
    fitness: float
    zeroed_by: str | None = None


@dataclass(frozen=True, slots=True)
class GenerationStatsRow:
    run_id: int
    generation: int
    best: float
    mean: float
    std: float
    best_so_far: float
    diversity: float | None
    diversity_paper: float | None
    evaluations: int
    wall_seconds: float
    created_at: datetime


@dataclass(frozen=True, slots=True)
class NewRobot:
    """A robot to insert as ``pending``; ``robot_id`` is chosen by the coordinator."""

    robot_id: int
    parent_id: int | None
    generation: int
    genome: str


@dataclass(frozen=True, slots=True)
class RobotResult:
    """What a worker reports for one robot. ``samples`` are (params, fitness) pairs in the
    order the learner evaluated them; ``sample_zeroed_by`` (empty, or one per sample) names
    the fitness rule that zeroed each sample (``outliers``, ``fall``, ``unstable``) or None."""

    fitness: float
    learned_params: Sequence[float]
    evaluations: int
    unstable_samples: int
    samples: Sequence[tuple[Sequence[float], float]]
    simulation_seconds: float
    optimizer_seconds: float
    wall_seconds: float
    node: str | None = None
    failed: bool = False
    error: str | None = None
    sample_zeroed_by: Sequence[str | None] = ()
    fingerprint: str | None = None


@dataclass(frozen=True, slots=True)
class GenerationStats:
    """Fitness statistics of a generation's population, as the coordinator computed them.
    Diversity (both measures) is not here: it is written later with ``set_diversity``."""

    best: float
    mean: float
    std: float
    best_so_far: float
    wall_seconds: float


@dataclass(frozen=True, slots=True)
class StudyRow:
    id: int
    name: str
    design: dict[str, Any]
    """The validated design: ``robofarm.experiments.design.StudyDesign.to_json``."""
    created_at: datetime
