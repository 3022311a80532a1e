"""Request and response bodies of ``/studies``: a design to create, a study's progress.

A design has the shape of a study's TOML file (``robofarm study create``), so a file and
a request body are read by the same ``robofarm.experiments.design.parse_design``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from robofarm.api.schemas import RunStatus
from robofarm.experiments.studies import StudyStatus


class StudyCreate(BaseModel):
    """A study to create: a shipped design (``preset``) or a whole ``design`` object, the
    TOML file's keys (name, preset, seeds, base, factors), not both."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"preset": "paper-study"},
                {
                    "design": {
                        "name": "tiny",
                        "preset": "quick",
                        "seeds": [1, 2],
                        "base": {"generations": 2},
                        "factors": {
                            "survivor_selection": ["elitist", "generational"],
                            "learning_budget": [5, 1],
                        },
                    }
                },
            ]
        },
    )

    preset: Literal["paper-study", "paper-reduced"] | None = None
    design: dict[str, JsonValue] | None = Field(None, description="the design, as its TOML")
    confirm: bool = Field(
        False,
        description="make it even above the cost threshold (1 CPU-hour, as POST /jobs; the "
        "paper-study is about 35,000): without it such a study is a 422 saying its cost",
    )


class StudyRunPublic(BaseModel):
    id: int
    seed: int
    status: RunStatus
    generation: int
    last_generation: int
    evaluations: int
    max_evaluations: int
    best_so_far: float | None


class ConditionPublic(BaseModel):
    label: str = Field(description="the factor levels as key=value, ...")
    levels: dict[str, Any]
    runs: list[StudyRunPublic]
    evaluations: int
    max_evaluations: int
    finished: int = Field(description="runs that finished")


class StudyPublic(BaseModel):
    """A study's design and progress: ``ended`` when every run ended and some did not
    finish; ``eta_seconds`` at the rate since its first run started (null: unknown)."""

    id: int
    name: str
    design: dict[str, Any]
    created_at: datetime
    status: StudyStatus
    runs: int
    fraction_done: float = Field(ge=0.0, le=1.0)
    eta_seconds: float | None
    conditions: list[ConditionPublic]
