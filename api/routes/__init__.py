"""The endpoints, one module per resource, gathered into one router."""

from fastapi import APIRouter, Depends

from robofarm.api.auth import UNAUTHORIZED, authorize
from robofarm.api.routes import charts, health, jobs, media, page, robots, runs, studies

api_router = APIRouter()
api_router.include_router(health.router)
_guard = [Depends(authorize)]
"""Every resource behind the token (when the server has one); the page and /health stay
open so the dashboard can load and ask for it, and a health check needs no secret."""
api_router.include_router(runs.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(robots.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(studies.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(jobs.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(media.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(charts.router, dependencies=_guard, responses=UNAUTHORIZED)
api_router.include_router(page.router)

__all__ = ["api_router"]
