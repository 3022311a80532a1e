"""``GET /health``: is the service up and can it reach its database."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from robofarm.api.deps import SessionDep
from robofarm.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health")
def health(session: SessionDep) -> Health:
    """Answers only after a round trip to the database, so a load balancer or a client
    waiting for start-up learns that runs can really be launched (503 otherwise)."""
    session.execute(text("SELECT 1"))
    return Health(status="ok", database=session.get_bind().dialect.name)
