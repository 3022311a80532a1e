"""Stored data that no longer reads back: a 409 with the reason, never a 500.

A run's config and its robots' genomes were valid when written, but a database may hold
rows from another version of robofarm, or edited by hand. Reading one of those is a fact
about that run, not a server failure: the client is told which resource cannot be read and
why, and every other run keeps being served.
"""

from __future__ import annotations

import json
import logging

from fastapi import Request, status
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from robofarm.robot import GenomeError

log = logging.getLogger(__name__)

UNREADABLE: dict[int | str, dict[str, object]] = {
    409: {"description": "the run's stored config or the robot's genome cannot be built"}
}


def reason(error: Exception) -> str:
    """One line naming each field and rule (a validation error) or the genome's path."""
    if isinstance(error, ValidationError):
        text = "; ".join(
            f"{'.'.join(str(p) for p in item['loc']) or 'config'}: {item['msg']}"
            for item in error.errors()
        )
    else:
        text = str(error).strip()
    return (text.splitlines() or [type(error).__name__])[0][:500]


async def unreadable(request: Request, error: Exception) -> JSONResponse:
    """``GenomeError`` or a stored config's ``ValidationError`` met while answering."""
    why = reason(error)
    log.warning("%s: stored data cannot be built: %s", request.url.path, why)
    return JSONResponse(
        status_code=status.HTTP_409_CONFLICT,
        content={"detail": f"{request.url.path}: cannot be built from what is stored: {why}"},
    )


HANDLED: tuple[type[Exception], ...] = (GenomeError, ValidationError, json.JSONDecodeError)
