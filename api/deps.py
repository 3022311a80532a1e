"""Request dependencies: one database session per request and validated path values.

A session lives exactly as long as its request, so that nothing a request read or left
uncommitted leaks into the next; routes that write commit themselves.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy.orm import Session

from robofarm import db

MAX_ID = 2**31 - 1
"""Run ids are 32-bit integer columns: a larger id is a bad request, not a server error."""

RunId = Annotated[int, Path(gt=0, le=MAX_ID, description="the run's id")]
RobotId = Annotated[
    int, Path(ge=0, le=MAX_ID, description="the robot's id within its run (0: the first)")
]
"""Robot ids start at 0 in every run (the coordinator assigns them in birth order)."""


def get_sessions(request: Request) -> db.SessionFactory:
    sessions: db.SessionFactory = request.app.state.sessions
    return sessions


def get_session(sessions: Annotated[db.SessionFactory, Depends(get_sessions)]) -> Iterator[Session]:
    """The request's session; closed (rolling back whatever was not committed) after it."""
    with sessions() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]
