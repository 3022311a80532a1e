"""``/studies``: create a study (every run of a design, in one transaction), list the
studies, watch one's conditions, cancel all its runs.

Like ``POST /runs``, creating only writes ``queued`` runs; the coordinator beside the API
(or any ``robofarm coordinator``) drives them.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, status
from fastapi.exceptions import RequestValidationError

from robofarm import db
from robofarm.api.deps import SessionDep, StudyId
from robofarm.api.routes.lookup import NO_STUDY, study_or_404
from robofarm.api.study_schemas import ConditionPublic, StudyCreate, StudyPublic, StudyRunPublic
from robofarm.experiments.cost import runs_cost
from robofarm.experiments.design import StudyDesign, StudyError, parse_design, study_preset
from robofarm.experiments.posthoc import YES_ABOVE_CPU_HOURS
from robofarm.experiments.studies import StudyProgress, study_progress
from robofarm.worker.stack import current_without_mujoco

router = APIRouter(prefix="/studies", tags=["studies"])


def _design(body: StudyCreate) -> StudyDesign:
    """The validated design, or a 422 whose ``loc`` is the design's field."""
    if (body.preset is None) == (body.design is None):
        raise RequestValidationError(
            [{"type": "value_error", "loc": ("body",), "msg": "give preset or design, one"}]
        )
    try:
        if body.design is None:
            return study_preset(str(body.preset))
        return parse_design(body.design)
    except StudyError as error:
        loc = ("body", "design", *error.field.split("."))
        raise RequestValidationError(
            [{"type": "value_error", "loc": loc, "msg": str(error)}]
        ) from None


def _public(progress: StudyProgress) -> StudyPublic:
    conditions = [
        ConditionPublic(
            label=condition.label,
            levels=condition.levels,
            runs=[
                StudyRunPublic.model_validate(run, from_attributes=True) for run in condition.runs
            ],
            evaluations=condition.evaluations,
            max_evaluations=condition.max_evaluations,
            finished=condition.finished,
        )
        for condition in progress.conditions
    ]
    return StudyPublic(
        id=progress.id,
        name=progress.name,
        design=progress.design,
        created_at=progress.created_at,
        status=progress.status,
        runs=sum(len(condition.runs) for condition in conditions),
        fraction_done=progress.fraction_done,
        eta_seconds=progress.eta_seconds,
        conditions=conditions,
    )


@router.post("", status_code=status.HTTP_201_CREATED)
def create_study(body: StudyCreate, session: SessionDep) -> StudyPublic:
    """Queue every run of a design. The whole design, every condition's config included,
    is validated before anything is written, and the study and its runs are one
    transaction: a bad value is a 422 naming the design's field and leaves nothing; so is
    a study above the cost threshold without ``confirm``, whose message says the cost
    (``robofarm study create``'s ``--yes``)."""
    design = _design(body)
    cost = runs_cost([run.config for run in design.runs()])
    if cost.needs_yes and not body.confirm:
        raise RequestValidationError(
            [
                {
                    "type": "value_error",
                    "loc": ("body", "confirm"),
                    "msg": f"{cost.cost_line()}; above the {YES_ABOVE_CPU_HOURS:g} CPU-hour "
                    "threshold: send confirm: true to make it",
                }
            ]
        )
    runs = [
        db.NewStudyRun(
            config=run.config.model_dump(mode="json"), seed=run.seed, condition=run.condition.label
        )
        for run in design.runs()
    ]
    study_id, _ = db.create_study(
        session,
        name=design.name,
        design=design.to_json(),
        runs=runs,
        stack=current_without_mujoco().as_dict(),
    )
    session.commit()
    return _public(study_progress(session, study_or_404(session, study_id)))


@router.get("")
def list_studies(session: SessionDep) -> list[StudyPublic]:
    """Every study, oldest first, with its progress."""
    return [_public(study_progress(session, study)) for study in db.list_studies(session)]


@router.get("/{study_id}", responses=NO_STUDY)
def get_study(study_id: StudyId, session: SessionDep) -> StudyPublic:
    """The study's design and each condition's runs, progress and the time left."""
    return _public(study_progress(session, study_or_404(session, study_id)))


@router.post("/{study_id}/cancel", responses=NO_STUDY)
def cancel_study(study_id: StudyId, session: SessionDep) -> StudyPublic:
    """Cancel every run of the study that has not ended (their coordinators stop)."""
    study = study_or_404(session, study_id)
    db.cancel_study(session, study.id)
    session.commit()
    return _public(study_progress(session, study))


@router.get("/{study_id}/curves", responses=NO_STUDY)
def study_curves(
    study_id: StudyId,
    session: SessionDep,
    band: Annotated[
        Literal["std", "ci"], Query(description="spread: standard deviation or 95 % CI")
    ] = "std",
) -> dict[str, Any]:
    """Each condition's mean and spread of best-so-far and of the paper's diversity over
    generations and over evaluations (``x``, ``mean``, ``low``, ``high``; null where no
    run has a value), its runs' ids, and the tests of best-so-far at the last generation
    both conditions of a pair reached (Mann-Whitney with A12, Wilcoxon over the pairs that
    seeds make, Holm-corrected): the dashboard's study view, the report's numbers."""
    from robofarm.analysis.live import study_curves as curves

    return curves(session, study_or_404(session, study_id), spread=band)
