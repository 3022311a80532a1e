"""``robofarm report``: a directory a researcher can read, plot from and keep.

Everything is computed in memory before the first file is written, so bad input or an
unreadable database leaves the directory as it was. A directory that already holds
anything is refused unless ``force`` is given; even then only the report's own files are
written over, so nothing else a user keeps there is ever lost. The robots figure
(``analysis.robots``) is drawn too where OpenGL allows; where it does not, the report is
written without it and ``WrittenReport.robots_note`` says why.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from sqlalchemy import URL

from robofarm.analysis.budget import (
    BUDGET_FILES,
    BudgetStudy,
    budget_files,
    budget_markdown,
    load_budget,
)
from robofarm.analysis.conditions import Condition, group_conditions
from robofarm.analysis.figures import FIGURES, render
from robofarm.analysis.load import Dataset, load_dataset
from robofarm.analysis.plots import PLOT_FILES, BandKind, plot_files
from robofarm.analysis.posthoc import (
    POSTHOC_CSV,
    PosthocRun,
    load_posthoc,
    posthoc_csv,
    posthoc_table,
    table1_markdown,
)
from robofarm.analysis.stats import evaluation_grid
from robofarm.analysis.summary import Stacks, summary_markdown
from robofarm.analysis.table import generations_csv

__all__ = [
    "CSV_FILE",
    "DEFAULT_OUT",
    "REPORT_FILES",
    "SUMMARY_FILE",
    "WrittenReport",
    "build_report",
    "write_report",
]

DEFAULT_OUT: Final = "report"
SUMMARY_FILE: Final = "summary.md"
CSV_FILE: Final = "generations.csv"
REPORT_FILES: Final = (
    SUMMARY_FILE,
    CSV_FILE,
    *(figure.filename for figure in FIGURES),
    *PLOT_FILES,
)
"""The files of every report; ``posthoc.csv`` (``analysis.posthoc``), ``budget.pdf``,
``.png`` and ``.svg`` (``analysis.budget``) and ``robots.png`` come on top where there is
something to put in them."""


@dataclass(frozen=True, slots=True, kw_only=True)
class WrittenReport:
    """Where the report went and what it covers, for the command's one-line answer."""

    out: Path
    files: tuple[Path, ...]
    runs: int
    conditions: int
    in_progress: tuple[int, ...]
    robots: Path | None = None
    """The robots figure (``robots.png``), or None where it could not be drawn ..."""
    robots_note: str | None = None
    """... and then why."""


def build_report(
    dataset: Dataset,
    *,
    by: Sequence[str] | None = None,
    band: BandKind = "std",
    posthoc: Mapping[int, PosthocRun] | None = None,
    budget: BudgetStudy | None = None,
    stacks: Stacks | None = None,
) -> tuple[tuple[Condition, ...], dict[str, str | bytes]]:
    """The conditions and every file's text, by file name: a pure function of the
    dataset, so the same database gives byte-identical files. Runs are grouped by ``by``
    (``--by``), else by their studies' factors, else by the keys that vary between them.
    Where runs have finished post-hoc jobs (``posthoc``), the summary ends with the
    paper's Table 1 and ``posthoc.csv`` holds its runs; with a finished budget study
    (``budget``), the summary states its samples to 50 % and 90 % and ``budget.*`` draws
    its figure. With ``stacks`` (each run's recorded stack, by id) the summary names the
    physics stacks that simulated the runs and says where a condition mixes them."""
    conditions = group_conditions(dataset.runs, by=by if by is not None else dataset.factors)
    grid = evaluation_grid(dataset.runs)
    table = posthoc_table(conditions, posthoc or {})
    summary = summary_markdown(dataset, conditions, stacks=stacks)
    if table:
        summary = summary.rstrip("\n") + "\n\n" + table1_markdown(table).rstrip("\n") + "\n"
    if budget is not None:
        summary = summary.rstrip("\n") + "\n\n" + budget_markdown(budget)
    files: dict[str, str | bytes] = {
        SUMMARY_FILE: summary,
        CSV_FILE: generations_csv(conditions),
    }
    if table:
        files[POSTHOC_CSV] = posthoc_csv(table)
    for figure in FIGURES:
        files[figure.filename] = render(conditions, figure, grid=grid)
    files.update(plot_files(conditions, band=band))  # the paper's four panels, matplotlib
    if budget is not None:
        files.update(budget_files(budget))
    return conditions, files


def _check_out(out: Path, *, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out}: exists and is not a directory")
    if out.is_dir() and not force and any(out.iterdir()):
        raise ValueError(
            f"--out: {out}: not empty (choose another directory, or --force to write the "
            "report's files over; nothing else in it is touched)"
        )


def write_whole(path: Path, text: str | bytes) -> None:
    """Whole file or nothing: a killed report never leaves a truncated figure behind."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if isinstance(text, bytes):
            temporary.write_bytes(text)
        else:
            with open(temporary, "w", encoding="utf-8", newline="") as stream:
                stream.write(text)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def write_report(
    *,
    url: str | URL | None,
    out: Path | str = DEFAULT_OUT,
    run_ids: Sequence[int] | None = None,
    study_id: int | None = None,
    by: Sequence[str] | None = None,
    band: BandKind = "std",
    force: bool = False,
    robots: bool = True,
) -> WrittenReport:
    """Read the runs (all, or ``run_ids``) from the database at ``url`` and write the
    report into ``out``, with the robots figure unless ``robots`` is False; ``study_id``
    selects a study's runs, ``by`` the config keys that make the conditions, ``band``
    the spread of ``figure.pdf``/``.png``/``.svg`` (standard deviation or 95 % CI). Bad input
    raises ``ValueError`` naming ``--db``, ``--runs``, ``--study``, ``--by`` or ``--out``,
    before anything is written."""
    target = Path(out)
    _check_out(target, force=force)
    dataset = load_dataset(url, run_ids=run_ids, study_id=study_id)
    beside = read_beside(url, [run.id for run in dataset.runs])
    conditions, files = build_report(
        dataset,
        by=by,
        band=band,
        posthoc=beside.posthoc,
        budget=beside.budget,
        stacks=beside.stacks,
    )
    figure, note = _robots(url, conditions) if robots else (None, None)
    _check_out(target, force=force)  # again: the directory may have filled meanwhile
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out: {target}: cannot create ({error.strerror})") from None
    written = []
    for name, text in files.items():
        path = target / name
        write_whole(path, text)
        written.append(path)
    from robofarm.analysis.robots import ROBOTS_FILE

    if POSTHOC_CSV not in files:
        (target / POSTHOC_CSV).unlink(missing_ok=True)  # ours, from an earlier report
    for name in BUDGET_FILES:
        if name not in files:
            (target / name).unlink(missing_ok=True)
    robots_path = target / ROBOTS_FILE
    if figure is not None:
        write_whole(robots_path, figure)
    else:
        robots_path.unlink(missing_ok=True)  # ours, from an earlier report: now stale
    return WrittenReport(
        out=target,
        files=tuple(written),
        runs=len(dataset.runs),
        conditions=len(conditions),
        in_progress=tuple(run.id for run in dataset.runs if run.in_progress),
        robots=robots_path if figure is not None else None,
        robots_note=note,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class Beside:
    """What a report reads beside the runs' generations, in one connection."""

    posthoc: dict[int, PosthocRun]
    """The runs' post-hoc before and after."""
    budget: BudgetStudy | None
    """The database's latest finished budget study (whatever runs the report covers: a
    study of random robots has none), or None."""
    stacks: Stacks
    """Each run's recorded stack (None: recorded before runs stored one)."""
    phases: dict[int, str]
    """Each run's best robot's mirror phase (``same`` or ``alternating``), if asked for."""


def read_beside(url: str | URL | None, run_ids: Sequence[int], *, phases: bool = False) -> Beside:
    """The post-hoc results, the budget study, the stacks (and with ``phases`` the best
    robots' mirror phases) of ``run_ids``, on one engine (``load_dataset`` checked the
    database)."""
    from robofarm import db, robot

    wanted = set(run_ids)
    engine = db.make_engine(url)
    try:
        sessions = db.session_factory(engine)
        with sessions() as session:
            stacks = {run.id: run.stack for run in db.list_runs(session) if run.id in wanted}
            mirror: dict[int, str] = {}
            for run_id in run_ids if phases else ():
                best = db.best_robots(session, run_id, limit=1)
                if best:
                    mirror[run_id] = robot.loads(best[0].genome).mirror_phase
        return Beside(
            posthoc=load_posthoc(sessions, run_ids),
            budget=load_budget(sessions),
            stacks=stacks,
            phases=mirror,
        )
    finally:
        engine.dispose()


def _robots(
    url: str | URL | None, conditions: Sequence[Condition]
) -> tuple[bytes | None, str | None]:
    """The robots figure's PNG, or why it cannot be drawn here. Imported only now: the
    rest of the report needs no MuJoCo."""
    from robofarm.analysis.robots import pick_robots, robots_figure
    from robofarm.worker.render import RenderError

    try:
        return robots_figure(conditions, pick_robots(url, conditions)), None
    except RenderError as error:
        return None, str(error)
