"""The body of a "not ready yet" answer for a robot's video (the 202)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class MediaPending(BaseModel):
    """A video being drawn (or queued behind another): ask again after ``retry_after``."""

    status: Literal["queued", "rendering"]
    detail: str
    frames_done: int = Field(description="frames drawn so far")
    frames: int = Field(description="frames in the video (0 until drawing starts)")
    retry_after: int = Field(description="seconds to wait before asking again")
