"""``/runs``: launch runs, list them, watch one's progress, curves and best robots, cancel.

A launched run is only written (status ``queued``); a coordinator, the one ``robofarm
serve`` starts beside the API or any ``robofarm coordinator`` on the same database,
claims and drives it.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Request, Response, status

from robofarm import db
from robofarm.api import queries
from robofarm.api.deps import MAX_ID, RunId, SessionDep
from robofarm.api.routes.lookup import NO_RUN, run_or_404
from robofarm.api.schemas import (
    GenerationPublic,
    RobotPublic,
    RunCreate,
    RunDetail,
    RunProgress,
    RunPublic,
    RunStatus,
)
from robofarm.api.validation import run_config
from robofarm.worker.stack import current

router = APIRouter(prefix="/runs", tags=["runs"])


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    responses={429: {"description": "this client queued too many runs in the last minute"}},
)
def launch_run(body: RunCreate, session: SessionDep, request: Request) -> RunDetail:
    """Queue a run. The whole config is validated before anything is written: a bad value
    is a 422 naming the request field and the rule, and leaves no run behind. The
    server's limits (in this API's description) apply: a run over one is a 422 naming the
    field, and a client queueing too many runs a minute gets a 429."""
    config = run_config(body, limits=request.app.state.settings.limits)
    request.app.state.rate_limiter.hit(request.client.host if request.client else "unknown")
    run_id = db.create_run(
        session,
        config=config.model_dump(mode="json"),
        seed=config.seed,
        name=body.name,
        stack=current().as_dict(),
    )
    session.commit()
    return RunDetail.model_validate(run_or_404(session, run_id), from_attributes=True)


MAX_PAGE = 1000
"""The most runs one ``GET /runs`` answers with."""


@router.get(
    "",
    responses={
        200: {
            "headers": {
                "X-Total-Count": {
                    "description": "how many runs match, all pages together",
                    "schema": {"type": "integer"},
                }
            }
        }
    },
)
def list_runs(
    session: SessionDep,
    response: Response,
    wanted: Annotated[RunStatus | None, Query(alias="status", description="only these")] = None,
    limit: Annotated[
        int, Query(ge=1, le=MAX_PAGE, description="at most this many runs (a page)")
    ] = 100,
    offset: Annotated[int, Query(ge=0, le=MAX_ID, description="skip this many runs first")] = 0,
) -> list[RunPublic]:
    """The runs in the database (or those with ``?status=``), oldest first, a page at a
    time: ``limit`` (default 100, at most 1000) after ``offset``; the ``X-Total-Count``
    header says how many there are in all."""
    response.headers["X-Total-Count"] = str(db.count_runs(session, status=wanted))
    return [
        RunPublic.model_validate(run, from_attributes=True)
        for run in db.list_runs(session, status=wanted, limit=limit, offset=offset)
    ]


@router.get("/{run_id}", responses=NO_RUN)
def run_progress(run_id: RunId, session: SessionDep) -> RunProgress:
    """The run's progress: generations and function evaluations done and to go, best so
    far, the latest diversity, and the current generation's robots back."""
    return queries.progress(session, run_or_404(session, run_id))


@router.get("/{run_id}/generations", responses=NO_RUN)
def generations(run_id: RunId, session: SessionDep) -> list[GenerationPublic]:
    """Statistics of every completed generation, in order: the curves of performance over
    generations and over function evaluations, and of diversity."""
    run = run_or_404(session, run_id)
    return [
        GenerationPublic.model_validate(stats, from_attributes=True)
        for stats in db.generation_stats(session, run.id)
    ]


@router.get("/{run_id}/best", responses=NO_RUN)
def best_robots(
    run_id: RunId,
    session: SessionDep,
    limit: Annotated[int, Query(ge=1, le=1000, description="how many robots")] = 10,
) -> list[RobotPublic]:
    """The run's best evaluated robots, best first, each with its genome."""
    run = run_or_404(session, run_id)
    return [queries.robot_public(row) for row in db.best_robots(session, run.id, limit=limit)]


@router.post(
    "/{run_id}/cancel",
    responses={**NO_RUN, 409: {"description": "the run already ended"}},
)
def cancel_run(run_id: RunId, session: SessionDep) -> RunPublic:
    """Cancel a queued or running run, as ``robofarm cancel`` does: its coordinator stops
    within a lease renewal and cancels its Ray tasks; what was evaluated is kept. A
    coordinator evaluating in-process (``--local``) notices only between robots."""
    try:
        queries.cancel(session, run_id)
    except db.NotFoundError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=str(error)) from None
    except queries.RunEndedError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, detail=str(error)) from None
    session.commit()
    return RunPublic.model_validate(run_or_404(session, run_id), from_attributes=True)
