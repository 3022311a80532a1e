"""``/runs/{run_id}/robots/{robot_id}/image.png`` and ``/video.mp4``: a robot seen.

The still is drawn inside its request the first time (a frame costs well under a second)
and the video in the background: 202 with ``Retry-After`` until it is on disk, then 200
with the file (byte ranges served, so a browser's video element can seek). Where nothing
can be drawn (no OpenGL on the server, the render extra missing) both answer 503 with
the reason, for the page to show in the picture's place: a robot that cannot be drawn
never breaks a response with a 500.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import FileResponse, JSONResponse, Response

from robofarm.api.deps import RobotId, RunId, SessionDep
from robofarm.api.media import Rendering
from robofarm.api.media_deps import MediaDep
from robofarm.api.media_schemas import MediaPending
from robofarm.api.routes.lookup import NO_ROBOT, robot_or_404
from robofarm.coordinator.stored import stored_trial
from robofarm.worker.render import RenderError

router = APIRouter(prefix="/runs/{run_id}/robots/{robot_id}", tags=["media"])

RETRY_AFTER = 2
_CACHE = {"Cache-Control": "public, max-age=86400"}  # a robot's picture never changes
_NO_GL: dict[int | str, dict[str, Any]] = {
    503: {"description": "nothing can be drawn on this server (the reason in `detail`)"}
}


def _unavailable(error: RenderError) -> HTTPException:
    return HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, detail=str(error))


@router.get(
    "/image.png",
    response_class=FileResponse,
    responses={
        **NO_ROBOT,
        **_NO_GL,
        200: {"content": {"image/png": {}}, "description": "the body at its start"},
    },
)
def robot_image(run_id: RunId, robot_id: RobotId, session: SessionDep, media: MediaDep) -> Response:
    """A PNG of the robot's body standing at its start on its run's terrain."""
    run, row = robot_or_404(session, run_id, robot_id)
    try:
        path = media.still(f"run{run.id}-robot{row.robot_id}", stored_trial(run.config, row))
    except RenderError as error:
        raise _unavailable(error) from None
    return FileResponse(path, media_type="image/png", headers=_CACHE)


@router.get(
    "/video.mp4",
    response_class=FileResponse,
    responses={
        **NO_ROBOT,
        **_NO_GL,
        200: {"content": {"video/mp4": {}}, "description": "the gait over the whole trial"},
        202: {"model": MediaPending, "description": "being drawn: ask again"},
        409: {"description": "the robot is not evaluated yet: its gait is not known"},
    },
)
def robot_video(run_id: RunId, robot_id: RobotId, session: SessionDep, media: MediaDep) -> Response:
    """An H.264 MP4 of the robot's trial with its learned controller under its run's
    physics, the start and end marked; the fitness it shows is the recorded one."""
    run, row = robot_or_404(session, run_id, robot_id)
    if row.status != "done":
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            detail=f"run {run.id}: robot {row.robot_id} is {row.status}: its gait is not known yet",
        )
    try:
        state = media.video(f"run{run.id}-robot{row.robot_id}", stored_trial(run.config, row))
    except RenderError as error:
        raise _unavailable(error) from None
    if not isinstance(state, Rendering):
        return FileResponse(state, media_type="video/mp4", headers=_CACHE)
    if state.queued:
        detail = f"robot {row.robot_id}'s video is queued behind another"
    else:
        detail = (
            f"drawing robot {row.robot_id}'s video: {state.frames_done} of {state.frames} frames"
        )
    body = MediaPending(
        status="queued" if state.queued else "rendering",
        detail=detail,
        frames_done=state.frames_done,
        frames=state.frames,
        retry_after=RETRY_AFTER,
    )
    return JSONResponse(
        body.model_dump(),
        status_code=status.HTTP_202_ACCEPTED,
        headers={"Retry-After": str(RETRY_AFTER), "Cache-Control": "no-store"},
    )
