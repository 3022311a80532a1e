"""Request and response bodies: what a client sends and gets back, field by field.

Responses are built from ``db.rows`` snapshots, never from ORM objects, so a body never
depends on a session still being open. Times are UTC, ISO 8601.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue, StrictInt, field_validator

from robofarm.coordinator.config import GENERATIONS_MEANING
from robofarm.worker.stack import UNKNOWN

RunStatus = Literal["queued", "running", "finished", "failed", "cancelled"]
"""``db.RUN_STATUSES`` as a type, so that ``?status=`` is validated and documented (a test
keeps the two equal)."""

Preset = Literal["quick", "paper"]


class Health(BaseModel):
    status: Literal["ok"]
    database: str = Field(description="the database's dialect: sqlite or postgresql")


class RunCreate(BaseModel):
    """A run to launch: a preset, then dotted ``key: value`` overrides, as ``robofarm run
    --preset P --set key=value --seed S --name N`` takes them, validated by the same
    ``build_config`` so that the API and the CLI accept and refuse the same configs."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "preset": "quick",
                    "overrides": {"population_size": 6, "mutation.sigma": 0.2},
                    "seed": 7,
                    "name": "demo",
                }
            ]
        },
    )

    preset: Preset = Field(
        "quick", description="the run preset the overrides apply over: quick (the default) or paper"
    )
    overrides: dict[str, JsonValue] = Field(
        default_factory=dict,
        description="config keys over the preset, dotted for nesting (`robofarm config show "
        f"PRESET` lists them with their meanings); generations counts the {GENERATIONS_MEANING}",
    )
    seed: StrictInt | None = Field(
        None, description="the run's seed (default: the preset's, 0); a JSON integer"
    )
    name: str | None = Field(None, max_length=200, description="a label for the run")


class RunPublic(BaseModel):
    """A run as listed: who it is and how far it got."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str | None
    status: RunStatus
    seed: int
    generation: int = Field(description="last completed generation; -1 before the first")
    evaluations: int = Field(description="function evaluations of the completed generations")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    study_id: int | None = Field(None, description="the study it belongs to (null: none)")
    condition: str | None = Field(
        None, description="its study's condition: the factor levels it runs, key=value, ..."
    )


class RunDetail(RunPublic):
    """A run with its whole validated config (every default filled in), and the software
    that simulates it."""

    config: dict[str, Any]
    error: str | None
    stack: dict[str, Any] | None = Field(
        None,
        description="the software that simulates the run, recorded when it was created: "
        "robofarm's version and git revision, Python's, the physics packages' (mujoco, "
        "numpy, scipy, scikit-learn, scikit-optimize), whether the native collision filter "
        "is active, the platform, and their fingerprint; null for a run recorded before "
        "stacks were",
    )
    fingerprint: str = Field(
        UNKNOWN,
        description="the fingerprint of the run's physics stack: only nodes with the same "
        "one evaluate its robots; unknown for a run recorded before stacks were",
    )
    waiting: str | None = Field(
        None,
        description="why the run makes no progress now, in one line (e.g. no node of the "
        "farm has its physics); null when nothing holds it up",
    )

    @field_validator("fingerprint", mode="before")
    @classmethod
    def _unknown_fingerprint(cls, value: object) -> object:
        return UNKNOWN if value is None else value


class RunProgress(RunDetail):
    """What a progress bar shows, the same figures as the CLI's (``coordinator.runner.
    Progress``), read from the database so any client sees any coordinator's run."""

    coordinator: str | None = Field(description="the coordinator holding the run's lease")
    last_generation: int = Field(
        description="the final generation's index: 0 is the initial population, so a run "
        "evaluates generations 0 to last_generation (the config's generations, or what "
        "max_evaluations allows)"
    )
    current_generation: int = Field(description="the generation being evaluated, or the last")
    max_evaluations: int
    live_evaluations: int = Field(
        description="evaluations including the current generation's robots already back"
    )
    fraction_done: float = Field(ge=0.0, le=1.0, description="live_evaluations / max")
    best_so_far: float | None = Field(description="best fitness of any robot evaluated so far")
    diversity: float | None = Field(
        description="mean pairwise tree edit distance (zss: Zhang-Shasha, unit costs) of the "
        "latest generation whose diversity is written"
    )
    diversity_paper: float | None = Field(
        description="the same generation's mean pairwise tree edit distance as the paper "
        "computes it (top-down); null for generations recorded before it was stored"
    )
    diversity_generation: int | None = Field(
        description="the generation that diversity and diversity_paper are of"
    )
    robots_done: int = Field(description="robots of the current generation with a result")
    robots_failed: int = Field(description="of those, the ones whose evaluation failed")
    robots_total: int = Field(description="robots the current generation evaluates")


class GenerationPublic(BaseModel):
    """One completed generation's population statistics: plot best, mean and best_so_far
    against ``generation`` or ``evaluations``, and ``diversity`` (zss) and
    ``diversity_paper`` (the paper's top-down tree edit distance) against either."""

    model_config = ConfigDict(from_attributes=True)

    generation: int
    best: float
    mean: float
    std: float
    best_so_far: float
    diversity: float | None = Field(
        description="mean pairwise tree edit distance (zss: Zhang-Shasha, unit costs) of the "
        "population's genome trees; null until computed (just after the rest)"
    )
    diversity_paper: float | None = Field(
        description="mean pairwise tree edit distance as the paper computes it (top-down: "
        "whole subtrees inserted or deleted), the measure of its figures; null until "
        "computed, and for generations recorded before it was stored"
    )
    evaluations: int = Field(description="function evaluations once this generation was done")
    wall_seconds: float
    created_at: datetime


RobotStatus = Literal["pending", "done", "failed"]


class RobotPublic(BaseModel):
    """An evaluated robot with its genome (``robofarm.genome/1``: save it as a file and
    ``robofarm mjcf`` or ``robofarm evaluate`` it)."""

    robot_id: int
    parent_id: int | None
    generation: int = Field(description="the generation it was born in")
    status: RobotStatus
    fitness: float | None
    learned_params: list[float] | None
    evaluations: int | None
    unstable_samples: int
    genome: dict[str, Any]
    learned_genome: dict[str, Any] | None = Field(
        description="the genome with the controller it learned written into its hinges: the "
        "robot its fitness was measured as (`robofarm evaluate` it under the run's physics "
        "and duration to get the fitness back); null before it is evaluated"
    )


class Ancestor(BaseModel):
    """One robot of a lineage: enough to plot fitness against generation of birth."""

    model_config = ConfigDict(from_attributes=True)

    robot_id: int
    generation: int = Field(description="the generation it was born in")
    fitness: float | None = Field(description="0 for a robot whose evaluation failed")


class RobotDetail(RobotPublic):
    """One robot: everything ``/best`` gives, plus where it came from and how long it
    lasted, the questions asked of a robot once it is found."""

    lineage: list[Ancestor] = Field(
        description="its ancestors, nearest first: the parent, the grandparent, ... back to "
        "a robot of the initial population (generation 0); empty for one of those"
    )
    survived: list[int] = Field(
        description="the generations whose population (after survivor selection) held it, "
        "in order; empty for a robot that never survived selection"
    )


class RobotListed(BaseModel):
    """A robot in a listing: no genome, so a page of a thousand stays small."""

    model_config = ConfigDict(from_attributes=True)

    robot_id: int
    parent_id: int | None = Field(description="the parent's robot_id; null in generation 0")
    generation: int = Field(description="the generation it was born in")
    status: RobotStatus
    fitness: float | None
    evaluations: int | None = Field(description="function evaluations it used; null if pending")


class SamplePublic(BaseModel):
    """One learning sample of a robot: the controller tried and how far it went."""

    idx: int = Field(description="position in the learning loop; 0 is the genome's own")
    params: list[float] = Field(description="the controller parameters tried")
    fitness: float
    best_so_far: float = Field(description="the best fitness over samples 0..idx")
    zeroed_by: str | None = Field(
        None,
        description="the paper's rule that set this sample's fitness to 0 (outliers, fall) or "
        "unstable; null when none did",
    )
