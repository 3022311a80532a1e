"""``.../charts/{name}.svg``: the dashboard's charts of a run, a robot and a study, drawn
by matplotlib on the server (``analysis.charts``) and sent as SVG.

The project draws every figure with matplotlib, so the page shows these files rather than
drawing curves itself. The same rows give the same bytes, so a client can compare what it
has; the page asks again whenever its poll sees a new generation. matplotlib is imported
inside the handlers, the first time a chart is asked for, so that ``robofarm serve`` and
every other route start without it.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from robofarm import db
from robofarm.api import queries
from robofarm.api.chart_schemas import RobotChart, RunChart, StudyChart
from robofarm.api.deps import RobotId, RunId, SessionDep, StudyId
from robofarm.api.routes.lookup import (
    NO_ROBOT,
    NO_RUN,
    NO_STUDY,
    robot_or_404,
    run_or_404,
    study_or_404,
)

router = APIRouter(tags=["charts"])

SVG = "image/svg+xml"
_SVG: dict[int | str, dict[str, Any]] = {
    200: {
        "content": {SVG: {"schema": {"type": "string"}}},
        "description": "the chart as SVG, drawn by matplotlib; each series a <g> whose id "
        "is the series' name",
    }
}
# A chart changes with every generation: the browser asks again instead of reusing one.
_FRESH = {"Cache-Control": "no-cache"}


def _svg(body: bytes) -> Response:
    return Response(body, media_type=SVG, headers=_FRESH)


@router.get(
    "/runs/{run_id}/charts/{name}.svg",
    response_class=Response,
    responses={**NO_RUN, **_SVG},
)
def run_chart(run_id: RunId, name: RunChart, session: SessionDep) -> Response:
    """A chart of the run's completed generations: ``fitness-generations`` and
    ``fitness-evaluations`` (best, mean with ± one standard deviation shaded, best so far;
    series ``best``, ``mean``, ``best_so_far``) and ``diversity`` (zss and the paper's
    tree edit distance; ``diversity``, ``diversity_paper``)."""
    from robofarm.analysis.charts import run_chart as draw

    run = run_or_404(session, run_id)
    return _svg(draw(name.value, db.generation_stats(session, run.id)))


@router.get(
    "/runs/{run_id}/robots/{robot_id}/charts/{name}.svg",
    response_class=Response,
    responses={**NO_ROBOT, **_SVG},
)
def robot_chart(
    run_id: RunId, robot_id: RobotId, name: RobotChart, session: SessionDep
) -> Response:
    """A chart of one robot: ``lineage``, the fitness of its ancestors by generation of
    birth ending at it (series ``lineage``, and ``robot`` for itself), or ``learning``, its
    samples' fitness and the best so far (``sample``, ``best_so_far``)."""
    from robofarm.analysis.charts import Ancestor, learning_chart, lineage_chart

    _, row = robot_or_404(session, run_id, robot_id)
    if name is RobotChart.learning:
        curve = queries.learning_curve(session, row)
        return _svg(learning_chart([(s.idx, s.fitness, s.best_so_far) for s in curve]))
    detail = queries.robot_detail(session, row)
    ancestors = [Ancestor(a.robot_id, a.generation, a.fitness) for a in detail.lineage]
    return _svg(lineage_chart(Ancestor(row.robot_id, row.generation, row.fitness), ancestors))


@router.get(
    "/studies/{study_id}/charts/{name}.svg",
    response_class=Response,
    responses={**NO_STUDY, **_SVG},
)
def study_chart(
    study_id: StudyId,
    name: StudyChart,
    session: SessionDep,
    band: Annotated[
        Literal["std", "ci"], Query(description="spread: standard deviation or 95 % CI")
    ] = "std",
) -> Response:
    """A chart of the study's conditions, ``/studies/{id}/curves`` drawn: best so far
    (``fitness-...``) or the paper's diversity (``diversity-...``) over generations or
    function evaluations, each condition's mean with its spread shaded (series
    ``series-0``, ``series-1``... in design order)."""
    from robofarm.analysis.charts import study_chart as draw
    from robofarm.analysis.live import study_curves

    curves = study_curves(session, study_or_404(session, study_id), spread=band)
    return _svg(draw(name.value, curves))
