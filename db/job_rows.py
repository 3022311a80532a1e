"""Snapshots of jobs and their tasks going in and out of ``db.jobs`` (as ``db.rows`` is
for runs): frozen, valid after the session closes, field names the columns'."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

__all__ = ["JobProgress", "JobRow", "JobTaskRow", "NewJobTask"]


@dataclass(frozen=True, slots=True, kw_only=True)
class NewJobTask:
    """One task of a job to create: what a later budget study needs as well as post-hoc
    learning, (genome, x0 or None, budget, seed, the robot it came from)."""

    idx: int
    genome: str
    budget: int
    seed: int
    x0: Sequence[float] | None = None
    source_run_id: int | None = None
    source_robot_id: int | None = None
    source_generation: int | None = None
    fitness_before: float | None = None


@dataclass(frozen=True, slots=True)
class JobRow:
    id: int
    kind: str
    name: str | None
    config: dict[str, Any]
    seed: int
    status: str
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    lease_owner: str | None
    lease_expires_at: datetime | None
    error: str | None
    source_run_id: int | None
    source_study_id: int | None
    stack: dict[str, Any] | None = None
    """The software recorded at creation (``worker.stack``); None: unknown."""
    fingerprint: str | None = None
    waiting: str | None = None
    """Why it makes no progress now, in one line (no node has its physics); None otherwise."""


@dataclass(frozen=True, slots=True)
class JobTaskRow:
    job_id: int
    idx: int
    source_run_id: int | None
    source_robot_id: int | None
    source_generation: int | None
    genome: str
    x0: tuple[float, ...] | None
    budget: int
    seed: int
    fitness_before: float | None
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
    finished_at: datetime | None
    fingerprint: str | None = None
    """The physics fingerprint of the node that evaluated it; None: unknown."""


@dataclass(frozen=True, slots=True, kw_only=True)
class JobProgress:
    """How far a job got: its tasks by status and the evaluations they hold."""

    tasks: int
    done: int
    failed: int
    evaluations: int
    max_evaluations: int

    @property
    def pending(self) -> int:
        return self.tasks - self.done - self.failed

    @property
    def fraction_done(self) -> float:
        return (self.done + self.failed) / self.tasks if self.tasks else 0.0
