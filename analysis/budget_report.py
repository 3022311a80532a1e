"""``robofarm budget-report``: one budget study's figure and table on their own.

``robofarm report`` adds the latest finished study to a report of runs; this writes one
study (any, by id) where there are no runs to report on, as for a study of random robots
only, or where a running study's tasks so far are wanted. Files are written as the
report's (whole or not at all, only our own names over a non-empty directory with
``force``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Final

from robofarm import db
from robofarm.analysis.budget import BUDGET_FILES, budget_files, budget_markdown, load_budget

__all__ = ["BUDGET_SUMMARY", "WrittenBudget", "write_budget_report"]

BUDGET_SUMMARY: Final = "budget.md"


@dataclass(frozen=True, slots=True, kw_only=True)
class WrittenBudget:
    out: Path
    job_id: int
    files: tuple[Path, ...]


def write_budget_report(
    *,
    sessions: db.SessionFactory,
    out: Path | str,
    job_id: int | None = None,
    force: bool = False,
) -> WrittenBudget:
    """Write ``budget.md`` and ``budget.pdf``/``.png``/``.svg`` for study ``job_id`` (None:
    the latest finished) into ``out``. Raises ValueError naming ``job`` or ``--out``."""
    from robofarm.analysis.report import _check_out, write_whole

    target = Path(out)
    _check_out(target, force=force)
    study = load_budget(sessions, job_id)
    if study is None:
        raise ValueError("job: no finished budget study in this database (robofarm budget-study)")
    files: dict[str, str | bytes] = {BUDGET_SUMMARY: budget_markdown(study)}
    files.update(budget_files(study))
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out: {target}: cannot create ({error.strerror})") from None
    written = []
    for name in (BUDGET_SUMMARY, *BUDGET_FILES):
        path = target / name
        write_whole(path, files[name])
        written.append(path)
    return WrittenBudget(out=target, job_id=study.job_id, files=tuple(written))
