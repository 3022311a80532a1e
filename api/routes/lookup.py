"""The run, robot or study a path names, or a 404 naming it: shared by every route module.

Looked up in the route, not in a dependency, so that a bad query parameter is a 422
whether or not the run exists.
"""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, status
from sqlalchemy.orm import Session

from robofarm import db

NO_RUN: dict[int | str, dict[str, Any]] = {404: {"description": "no run with this id"}}
NO_ROBOT: dict[int | str, dict[str, Any]] = {
    404: {"description": "no run with this id, or no robot with this id in the run"}
}
NO_STUDY: dict[int | str, dict[str, Any]] = {404: {"description": "no study with this id"}}


def run_or_404(session: Session, run_id: int) -> db.RunRow:
    run = db.get_run(session, run_id)
    if run is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"run {run_id}: no such run")
    return run


def robot_or_404(session: Session, run_id: int, robot_id: int) -> tuple[db.RunRow, db.RobotRow]:
    """The run and its robot; the run is checked first, so a 404 says which one is missing."""
    run = run_or_404(session, run_id)
    row = db.get_robot(session, run.id, robot_id)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"run {run_id}: no robot {robot_id}")
    return run, row


def study_or_404(session: Session, study_id: int) -> db.StudyRow:
    study = db.get_study(session, study_id)
    if study is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"study {study_id}: no such study")
    return study
