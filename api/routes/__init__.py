"""The endpoints, one module per resource, gathered into one router."""

from fastapi import APIRouter

from robofarm.api.routes import health, media, page, robots, runs, studies

api_router = APIRouter()
api_router.include_router(health.router)
api_router.include_router(runs.router)
api_router.include_router(robots.router)
api_router.include_router(studies.router)
api_router.include_router(media.router)
api_router.include_router(page.router)

__all__ = ["api_router"]
