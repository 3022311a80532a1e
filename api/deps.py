"""Request dependencies: one database session per request and validated path values.

A session lives exactly as long as its request, so that nothing a request read or left
uncommitted leaks into the next; routes that write commit themselves.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

import anyio.to_thread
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
StudyId = Annotated[int, Path(gt=0, le=MAX_ID, description="the study's id")]


def get_sessions(request: Request) -> db.SessionFactory:
    sessions: db.SessionFactory = request.app.state.sessions
    return sessions


async def get_session(
    sessions: Annotated[db.SessionFactory, Depends(get_sessions)],
) -> AsyncIterator[Session]:
    """The request's session; closed (rolling back whatever was not committed) after it.

    Made and closed here, on the event loop, rather than in a worker thread as a plain
    generator would be (a thread hop each way, which cost more than the request's
    queries): making one opens nothing, and closing a SQLite session is a local call.
    Closing a PostgreSQL one is a round trip to the server, so that is done in a thread.
    """
    session = sessions()
    try:
        yield session
    finally:
        if session.get_bind().dialect.name == "sqlite":
            session.close()
        else:
            await anyio.to_thread.run_sync(session.close)


SessionDep = Annotated[Session, Depends(get_session)]
