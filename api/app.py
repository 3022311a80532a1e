"""``create_app``: the FastAPI application over one database.

The engine is made and the schema migrated when the app is created, not on its first
request, so a bad URL or an unreachable database stops ``robofarm serve`` before it
listens (exit 2 or 1, one line) instead of surfacing as errors to clients later.
"""

from __future__ import annotations

import inspect
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import anyio.to_thread
from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DBAPIError, OperationalError
from sqlalchemy.pool import QueuePool

from robofarm import db
from robofarm.api.cache import FinishedRunCache, run_version
from robofarm.api.docs import install_docs
from robofarm.api.guard import BodyGuard, validation_error
from robofarm.api.media import MediaStore, default_media_dir
from robofarm.api.ratelimit import RateLimited, RateLimiter
from robofarm.api.routes import api_router
from robofarm.api.settings import ApiSettings
from robofarm.api.unreadable import HANDLED, unreadable
from robofarm.worker.render import View

log = logging.getLogger(__name__)

WORKER_THREADS = 8
"""Threads the (synchronous) routes run in, as many as the engine's pooled connections.
Starlette's default of 40 only made the threads fight over the GIL: under 20 concurrent
clients on 2 cores, 8 answer as many requests per second with a far shorter tail."""

_NO_TELEMETRY: dict[str, Any] = (
    {"telemetry": {"tracing": False, "metrics": False, "logs": False}}
    if "telemetry" in inspect.signature(FastAPI.__init__).parameters
    else {}
)
"""FastAPI's OpenTelemetry hook (0.16x) looked for a tracer provider on every request,
about 5 % of a light request's time; robofarm exports no telemetry."""


def create_app(
    *,
    database_url: str | None = None,
    media: MediaStore | None = None,
    settings: ApiSettings | None = None,
    api_token: str | None = None,
    auth_reads: bool = False,
    cache_finished: bool = False,
) -> FastAPI:
    """The API over ``database_url`` (default: ``$ROBOFARM_DATABASE_URL``, else the SQLite
    file ``robofarm.sqlite``), migrated to the current schema as every CLI command does.

    Raises ``ValueError`` for a bad URL and SQLAlchemy's ``OperationalError`` when the
    database cannot be reached. ``media`` caches the robots' pictures (default: 320x240
    stills and 25-fps videos in ``api.media.default_media_dir``). ``settings`` are the
    limits this server enforces (default: ``ApiSettings.from_env()``; a bad variable is a
    ``ValueError`` naming it). With ``api_token``, every mutating request needs it as a
    bearer token, and so does every read with ``auth_reads`` (``api.auth``); without one
    (a server on loopback) there is no authentication. With ``cache_finished`` (as
    ``robofarm serve`` runs it) the answers about finished runs are kept in memory
    (``api.cache``).
    """
    if api_token is not None and not api_token.strip():
        raise ValueError("api_token: empty")
    rules = ApiSettings.from_env() if settings is None else settings
    # Every route runs in one of WORKER_THREADS threads, each with at most one session: a
    # pool that size never opens and closes connections under load (the default 5 + 10
    # overflow churned a connection per request past 5 at once).
    engine = db.make_engine(database_url)
    if isinstance(engine.pool, QueuePool):  # not an in-memory SQLite's per-thread pool
        engine.dispose()
        engine = db.make_engine(database_url, pool_size=WORKER_THREADS, max_overflow=WORKER_THREADS)
    try:
        db.migrate(engine)
    except BaseException:
        engine.dispose()
        raise

    store = media or MediaStore(
        directory=default_media_dir(database_url),
        still=View(width=320, height=240),
        video=View(width=320, height=240, fps=25.0),
    )

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        anyio.to_thread.current_default_thread_limiter().total_tokens = WORKER_THREADS
        yield
        store.close()  # no video is drawn for a server that stopped
        engine.dispose()  # close pooled connections when the server stops

    app = FastAPI(
        title="robofarm",
        summary="Evolve modular robots in MuJoCo: launch runs, watch progress and diversity.",
        lifespan=lifespan,
        description=rules.describe(),
        # FastAPI's Swagger UI and ReDoc pages load their scripts from a CDN: api.docs
        # serves them, and the schema, from this server (reads, behind auth_reads).
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.settings = rules
    app.state.api_token = api_token.strip() if api_token is not None else None
    app.state.auth_reads = auth_reads
    app.state.rate_limiter = RateLimiter(per_minute=rules.runs_per_minute)
    app.add_exception_handler(RateLimited, _rate_limited)
    app.add_middleware(BodyGuard, max_body_bytes=rules.max_body_bytes)  # 413, strict JSON
    app.add_exception_handler(RequestValidationError, validation_error)  # no huge echoes
    app.state.sessions = db.session_factory(engine)
    app.state.media = store
    app.include_router(api_router)
    if cache_finished:
        app.add_middleware(
            FinishedRunCache,
            version=run_version(engine),
            token=lambda: app.state.api_token,
            auth_reads=lambda: app.state.auth_reads,
        )
    install_docs(app)
    app.add_exception_handler(db.NotFoundError, _not_found)
    app.add_exception_handler(OperationalError, _database_unavailable)
    app.add_exception_handler(db.TransientError, _database_unavailable)
    for unbuildable in HANDLED:  # a poisoned run answers 409 with its reason, never 500
        app.add_exception_handler(unbuildable, unreadable)
    return app


async def _rate_limited(_: Request, error: Exception) -> JSONResponse:
    """Too many runs from one client: 429, and when to try again."""
    wait = error.retry_after if isinstance(error, RateLimited) else 60.0
    return JSONResponse(
        status_code=status.HTTP_429_TOO_MANY_REQUESTS,
        content={"detail": str(error)},
        headers={"Retry-After": f"{wait:.0f}"},
    )


async def _not_found(_: Request, error: Exception) -> JSONResponse:
    """A run that vanished between two queries of one request (deleted meanwhile)."""
    return JSONResponse(status_code=status.HTTP_404_NOT_FOUND, content={"detail": str(error)})


async def _database_unavailable(_: Request, error: Exception) -> JSONResponse:
    """The database is down, restarting or locked: the client may retry, so 503, not 500."""
    cause = error.orig if isinstance(error, DBAPIError) and error.orig is not None else error
    reason = (str(cause).strip().splitlines() or [type(cause).__name__])[0]
    log.warning("database unavailable: %s", reason)
    return JSONResponse(
        status_code=status.HTTP_503_SERVICE_UNAVAILABLE,
        content={"detail": f"database unavailable: {reason}"},
    )
