"""Runs and their per-generation statistics, read from a robofarm database.

An analysis reads what the coordinator wrote and nothing else: the ``runs`` rows and their
``generation_stats`` through ``db``'s own queries, so the report sees exactly the numbers the
API shows. It never writes: no migration, no new SQLite file for a mistyped path, so a
report cannot change the database it describes.

Errors name the options as ``robofarm report`` spells them (``--db``, ``--runs``), because
that is where a bad value comes from.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

import numpy as np
import numpy.typing as npt
from sqlalchemy import URL, Engine, inspect

from robofarm import db
from robofarm.db.naming import db_option, require_existing

__all__ = [
    "IN_PROGRESS_STATUSES",
    "METRICS",
    "Dataset",
    "FloatArray",
    "RunData",
    "format_run_ids",
    "load_dataset",
    "load_runs",
    "parse_run_ids",
    "run_data",
]

FloatArray: TypeAlias = npt.NDArray[np.float64]

METRICS: Final = ("best_so_far", "best", "mean", "diversity", "diversity_paper")
"""The per-generation numbers compared across runs (``std`` is within one population).
``diversity`` is the zss tree edit distance, ``diversity_paper`` the paper's top-down one."""

IN_PROGRESS_STATUSES: Final = ("queued", "running")
"""Statuses of runs that may still gain generations: their curves are not final yet."""

_RUN_IDS_HINT: Final = "expected run ids like 1,2,5-9"
_ITEM: Final = re.compile(r"(\d+)(?:-(\d+))?")


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RunData:
    """One run's identity, config and curves, as arrays indexed like ``generation``.

    ``diversity`` (zss) and ``diversity_paper`` (the paper's top-down tree edit distance)
    are NaN where the coordinator has not stored them yet (they are computed off the
    critical path); ``diversity_paper`` also for generations recorded before it was stored.
    ``config`` is the stored config as written, nested sections and all.
    """

    id: int
    name: str | None
    seed: int
    status: str
    config: Mapping[str, Any]
    generation: npt.NDArray[np.int64]
    evaluations: FloatArray
    best: FloatArray
    mean: FloatArray
    std: FloatArray
    best_so_far: FloatArray
    diversity: FloatArray
    diversity_paper: FloatArray
    study_id: int | None = None
    """The study the run belongs to (``runs.study_id``), None for a run of no study."""

    def metric(self, name: str) -> FloatArray:
        if name not in METRICS:
            raise ValueError(f"metric: must be one of {', '.join(METRICS)}, got {name!r}")
        values: FloatArray = getattr(self, name)
        return values

    @property
    def last_generation(self) -> int:
        return int(self.generation[-1])

    @property
    def in_progress(self) -> bool:
        return self.status in IN_PROGRESS_STATUSES


@dataclass(frozen=True, slots=True, kw_only=True)
class Dataset:
    """The runs a report covers, and the selected runs it had to leave out because they
    have no completed generation yet (queued, or failed before generation 0)."""

    source: str
    runs: tuple[RunData, ...]
    without_generations: tuple[int, ...]
    factors: tuple[str, ...] | None = None
    """The factors of the studies the runs belong to (in their designs' order), the
    default grouping; None when some run belongs to no study."""


def parse_run_ids(text: str) -> list[int]:
    """``1,2,5-9`` as sorted distinct ids: the same spelling as ``cut -f`` and print
    dialogs, so a researcher can name a block of repetitions without listing them."""
    ids: set[int] = set()
    items = text.split(",")
    for raw in items:
        item = raw.strip()
        match = _ITEM.fullmatch(item)
        if match is None:
            raise ValueError(f"--runs: {item!r}: {_RUN_IDS_HINT}")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ValueError(f"--runs: {item!r}: a range must go upwards, like {last}-{first}")
        if last - first > 1_000_000:
            raise ValueError(f"--runs: {item!r}: a range may span at most 1,000,000 runs")
        ids.update(range(first, last + 1))
    return sorted(ids)


def format_run_ids(ids: Iterable[int]) -> str:
    """The inverse of ``parse_run_ids``: consecutive ids folded into ranges."""
    ordered = sorted(set(ids))
    parts: list[str] = []
    index = 0
    while index < len(ordered):
        end = index
        while end + 1 < len(ordered) and ordered[end + 1] == ordered[end] + 1:
            end += 1
        first, last = ordered[index], ordered[end]
        parts.append(str(first) if first == last else f"{first}-{last}")
        index = end + 1
    return ",".join(parts)


def run_data(run: db.RunRow, stats: Sequence[db.GenerationStatsRow]) -> RunData:
    """A run's rows as arrays. Needs at least one generation: a curve of nothing has no
    place in a mean over runs."""
    if not stats:
        raise ValueError(f"stats: run {run.id} has no completed generation")

    def column(name: str) -> FloatArray:
        return np.array([float(getattr(row, name)) for row in stats], dtype=np.float64)

    def optional(name: str) -> FloatArray:
        values = (getattr(row, name) for row in stats)
        return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)

    return RunData(
        id=run.id,
        name=run.name,
        seed=run.seed,
        status=run.status,
        config=run.config,
        generation=np.array([row.generation for row in stats], dtype=np.int64),
        evaluations=column("evaluations"),
        best=column("best"),
        mean=column("mean"),
        std=column("std"),
        best_so_far=column("best_so_far"),
        diversity=optional("diversity"),
        diversity_paper=optional("diversity_paper"),
        study_id=run.study_id,
    )


def load_runs(
    sessions: db.SessionFactory,
    *,
    run_ids: Sequence[int] | None = None,
    source: str = "this database",
) -> tuple[list[RunData], list[int]]:
    """The selected runs (all, by default) with their curves, and the selected ids that
    have no generation yet. An id not in the database is an error, never silently empty,
    and names ``source`` (the database's URL, as ``load_dataset`` passes it): with several
    databases about, a wrong ``--db`` is the likelier mistake.

    Each run's row is read before its statistics, so a run that completes a generation
    meanwhile shows at worst a stale status next to its newest curve, never the reverse.
    """
    with sessions() as session:
        if run_ids is None:
            runs = db.list_runs(session)
        else:
            found = {int(i): db.get_run(session, int(i)) for i in run_ids}
            missing = [i for i, row in found.items() if row is None]
            if missing:
                which = "run" if len(missing) == 1 else "runs"
                ids = ", ".join(str(i) for i in missing)
                raise ValueError(f"--runs: no {which} {ids} in {source}")
            runs = [row for row in found.values() if row is not None]
        loaded: list[RunData] = []
        empty: list[int] = []
        for run in sorted(runs, key=lambda r: r.id):
            stats = db.generation_stats(session, run.id)
            if stats:
                loaded.append(run_data(run, stats))
            else:
                empty.append(run.id)
    return loaded, empty


def _shown(url: URL) -> str:
    return url.render_as_string(hide_password=True)


def _database_url(url: str | URL | None, *, option: str = "--db") -> URL:
    """The parsed URL of an existing database, or an ``option`` error saying why not.

    A SQLite path must name an existing file: opening a mistyped one would create an
    empty database, and the report would blame the runs instead of the path. ``option``
    is how the caller's user spelled the URL (``--db`` for the CLI, ``url`` for Python).
    """
    try:
        parsed = db.parse_url(url)
    except ValueError as error:
        raise ValueError(f"{option}: {str(error).removeprefix('database url: ')}") from None
    if parsed.get_backend_name() == "sqlite":
        path = parsed.database
        if not path or path == ":memory:":
            raise ValueError(f"{option}: {_shown(parsed)!r}: an in-memory database holds no runs")
    try:
        return require_existing(url)
    except ValueError as error:
        raise ValueError(f"{option}: {str(error).removeprefix('--db: ')}") from None


def _check_schema(
    engine: Engine, shown: str, url: str | URL | None, *, option: str = "--db"
) -> None:
    if not inspect(engine).has_table("generation_stats"):
        raise ValueError(f"{option}: {shown}: not a robofarm database (no generation_stats table)")
    with engine.connect() as connection:
        revision = db.current_revision(connection)
    head = db.head_revision()
    if revision != head:
        raise ValueError(
            f"{option}: {shown}: schema revision {revision}, this robofarm reads {head} "
            f"(any other robofarm command, e.g. `robofarm runs{db_option(url)}`, upgrades it)"
        )


def _study_runs(sessions: db.SessionFactory, study_id: int, shown: str) -> list[int]:
    with sessions() as session:
        if db.get_study(session, study_id) is None:
            raise ValueError(f"--study: no study {study_id} in {shown}")
        return [run.id for run in db.list_runs(session, study_id=study_id)]


def _factors(sessions: db.SessionFactory, runs: Sequence[RunData]) -> tuple[str, ...] | None:
    from robofarm.experiments.design import factor_keys

    ids = {run.study_id for run in runs}
    if None in ids:
        return None
    with sessions() as session:
        studies = [db.get_study(session, int(i)) for i in sorted(i for i in ids if i is not None)]
    return tuple(factor_keys([study.design for study in studies if study is not None]))


def load_dataset(
    url: str | URL | None,
    *,
    run_ids: Sequence[int] | None = None,
    study_id: int | None = None,
) -> Dataset:
    """Everything a report needs from the database at ``url`` (``None``: as every robofarm
    command resolves it): the runs ``run_ids``, or those of the study ``study_id``, or
    every run; or a ``ValueError`` naming ``--db``, ``--runs`` or ``--study``."""
    parsed = _database_url(url)
    shown = _shown(parsed)
    engine = db.make_engine(parsed)
    try:
        _check_schema(engine, shown, url)
        sessions = db.session_factory(engine)
        if study_id is not None:
            study_runs = _study_runs(sessions, study_id, shown)
            wanted = set(study_runs if run_ids is None else run_ids)
            run_ids = [run for run in study_runs if run in wanted]
            if not run_ids:
                raise ValueError(f"--study: study {study_id} has none of these runs")
        runs, empty = load_runs(sessions, run_ids=run_ids, source=shown)
        factors = _factors(sessions, runs) if runs else None
    finally:
        engine.dispose()
    if not runs:
        if run_ids is not None:
            raise ValueError(
                f"--runs: {format_run_ids(run_ids)}: no completed generation in any of these runs"
            )
        if empty:
            raise ValueError(f"--db: {shown}: no run has a completed generation yet")
        raise ValueError(f"--db: {shown}: no runs (start one with `robofarm run{db_option(url)}`)")
    return Dataset(
        source=shown, runs=tuple(runs), without_generations=tuple(empty), factors=factors
    )
