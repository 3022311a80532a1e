"""Request and response bodies of ``/jobs``: a post-hoc job to make, a job's progress.

The body has the flags of ``robofarm posthoc``, and is planned by the same
``robofarm.experiments.posthoc``, so both make the same rows; ``confirm`` is the command's
``--yes``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from robofarm.api.deps import MAX_ID
from robofarm.api.schemas import RunStatus
from robofarm.experiments.posthoc import MAX_SAMPLES


class JobCreate(BaseModel):
    """A post-hoc job: every robot of one generation's population (``last``: each run's
    last) of ``runs`` or of a ``study``'s runs, one of them, learns ``samples`` more
    evaluations from its learned parameters. A job above the cost threshold needs
    ``confirm``."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"runs": [1], "samples": 500, "seed": 0}]},
    )

    kind: Literal["posthoc"] = "posthoc"
    runs: list[int] = Field(default_factory=list, max_length=10_000)
    study: int | None = Field(None, gt=0, le=MAX_ID)
    generation: Literal["last"] | int = Field("last", description="'last' or a number >= 0")
    samples: int = Field(500, ge=1, le=MAX_SAMPLES, description="evaluations per robot")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    name: str | None = Field(None, max_length=200)
    confirm: bool = Field(False, description="make it even above the cost threshold")


class JobCost(BaseModel):
    evaluations: int
    seconds_per_evaluation: float | None = Field(
        description="the source runs' measured wall seconds per evaluation (null: unmeasured)"
    )
    cpu_hours: float | None


class JobPublic(BaseModel):
    """A job and its progress: its tasks by status and the evaluations they hold."""

    id: int
    kind: str
    name: str | None
    status: RunStatus
    config: dict[str, Any]
    seed: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    error: str | None
    source_run_id: int | None
    source_study_id: int | None
    tasks: int
    tasks_done: int
    tasks_failed: int
    evaluations: int
    max_evaluations: int
    fraction_done: float = Field(ge=0.0, le=1.0)
    cost: JobCost | None = Field(None, description="set in the answer to POST /jobs")
