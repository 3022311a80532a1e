"""``/runs/{run_id}/robots``: the robots themselves, each with its genome, lineage,
learning curve and MJCF, and a light paginated listing of a run's robots.

Every robot a run created is here, including those that never made a population and
those still being evaluated: the database keeps them all (DESIGN: "Nothing lost"), and a
researcher following a lineage or a listing reaches any of them.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import Response

from robofarm import db
from robofarm.api import queries
from robofarm.api.deps import MAX_ID, RobotId, RunId, SessionDep
from robofarm.api.routes.lookup import NO_ROBOT, NO_RUN, robot_or_404, run_or_404
from robofarm.api.schemas import RobotDetail, RobotListed, SamplePublic

router = APIRouter(prefix="/runs/{run_id}/robots", tags=["robots"])

_MJCF: dict[int | str, dict[str, Any]] = {
    **NO_ROBOT,
    200: {
        "description": "the MJCF file, sent as a download: open it with "
        "`python -m mujoco.viewer --mjcf FILE`",
        "content": {"application/xml": {"schema": {"type": "string"}}},
    },
}


@router.get("", responses=NO_RUN)
def list_robots(
    run_id: RunId,
    session: SessionDep,
    generation: Annotated[
        int | None, Query(ge=0, le=MAX_ID, description="only the robots born in it")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=1000, description="robots per page")] = 100,
    offset: Annotated[int, Query(ge=0, le=MAX_ID, description="robots to skip")] = 0,
) -> list[RobotListed]:
    """The run's robots by robot_id (birth order), a page at a time, without genomes: ask
    for the next ``offset`` until a page comes back shorter than ``limit``."""
    run = run_or_404(session, run_id)
    rows = db.list_robots(session, run.id, generation=generation, limit=limit, offset=offset)
    return [RobotListed.model_validate(row, from_attributes=True) for row in rows]


@router.get("/{robot_id}", responses=NO_ROBOT)
def robot_detail(run_id: RunId, robot_id: RobotId, session: SessionDep) -> RobotDetail:
    """One robot with its genome and learned genome (as in ``/best``), its lineage back to
    the initial population, and the generations it survived."""
    _, row = robot_or_404(session, run_id, robot_id)
    return queries.robot_detail(session, row)


@router.get("/{robot_id}/samples", responses=NO_ROBOT)
def robot_samples(run_id: RunId, robot_id: RobotId, session: SessionDep) -> list[SamplePublic]:
    """The robot's learning curve: every sample in the order the learner tried it, with
    the best fitness so far (empty while the robot is pending)."""
    _, row = robot_or_404(session, run_id, robot_id)
    return queries.learning_curve(session, row)


@router.get("/{robot_id}/mjcf", response_class=Response, responses=_MJCF)
def robot_mjcf(run_id: RunId, robot_id: RobotId, session: SessionDep) -> Response:
    """The robot as MJCF, standing at its start on the terrain under the run's physics
    preset, what ``robofarm mjcf`` writes for its genome. The body only: its controller
    is not part of a MuJoCo model, so the genome as born and the learned genome give the
    same file, and the viewer shows the robot passive."""
    run, row = robot_or_404(session, run_id, robot_id)
    return Response(
        queries.robot_mjcf(run, row),
        media_type="application/xml",
        headers={
            "Content-Disposition": f"attachment; filename=run-{run.id}-robot-{row.robot_id}.xml"
        },
    )
