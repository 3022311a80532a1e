"""A robofarm database as tidy pandas frames: runs, generations and robots.

``robofarm report`` answers the paper's questions; anything else (a new plot, a model of
size against fitness, a notebook) starts from tables. ``load`` gives three, one row per
observation and one column per variable, so that ``groupby``, ``merge`` and ``plot`` work
without SQL and alike on SQLite and PostgreSQL: the rows are read through the schema's
own column types, so JSON (``runs.config``, ``robots.learned_params``) arrives decoded on
both databases (a plain ``pandas.read_sql`` gives JSON text on SQLite), and timestamps
as aware UTC datetimes.

Like ``analysis.load`` it only reads: no migration, no new SQLite file for a mistyped
path, and one snapshot (a read-only ``REPEATABLE READ`` transaction on PostgreSQL, one
SQLite read transaction), so a run written meanwhile never shows a generation its row
does not count yet. pandas is an optional dependency, the ``analysis`` extra (``pip install
-c requirements.lock -e '.[analysis]'`` in robofarm's checkout), imported only when ``load``
is called.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

from sqlalchemy import URL, Connection, Select, select
from sqlalchemy.exc import OperationalError

from robofarm import db
from robofarm.analysis.conditions import config_order, flatten_config
from robofarm.analysis.load import _check_schema, _database_url, _shown

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "CONFIG_PREFIX",
    "GENERATION_COLUMNS",
    "INSTALL_HINT",
    "RUN_COLUMNS",
    "Frames",
    "load",
]

INSTALL_HINT: Final = (
    "robofarm.analysis.load needs pandas, the analysis extra: "
    "pip install -c requirements.lock -e '.[analysis]'"
)

CONFIG_PREFIX: Final = "config."
"""The runs frame's config columns are ``config.`` and the flattened key
(``config.mutation.sigma``): the config has keys that would read as the run's own
columns (``seed``, ``generations`` next to ``generation``)."""

RUN_COLUMNS: Final = (
    "run_id",
    "name",
    "status",
    "seed",
    "study_id",
    "study",
    "condition",
    "fingerprint",
    "stack",
    "generation",
    "evaluations",
    "created_at",
    "started_at",
    "finished_at",
    "updated_at",
    "lease_owner",
    "lease_expires_at",
    "error",
)
"""The runs frame's columns before the factors' and the config's: the ``runs`` columns
(``id`` as ``run_id``, the key the other frames join on) and the study's name."""

GENERATION_COLUMNS: Final = tuple(column.name for column in db.GenerationStat.__table__.columns)
"""Every ``generation_stats`` column, ``run_id`` and ``generation`` first."""

ROBOT_COLUMNS: Final = tuple(
    column.name for column in db.Robot.__table__.columns if column.name != "genome"
)
"""Every ``robots`` column but the genome, which ``load(..., genomes=True)`` adds."""

_NULLABLE_INTEGERS: Final = ("study_id", "parent_id", "evaluations")
"""Integer columns that may hold NULLs (``evaluations`` of a pending robot): pandas'
``Int64``, not floats with NaN, so that ids still join and compare exactly."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Frames:
    """The runs, their generations and their robots, joined by ``run_id``.

    ``runs``: one row per run (``RUN_COLUMNS``, then one column per factor of the runs'
    studies holding the run's level, None for a run whose study has no such factor or
    that belongs to no study, then the config flattened, ``config.mutation.sigma``).
    ``generations``: one row per (``run_id``, ``generation``), every statistic stored.
    ``robots``: one row per (``run_id``, ``robot_id``), every column of ``robots``
    (``generation`` is the birth generation), ``learned_params`` a list of floats; with
    ``genomes=True`` also ``genome``, ``modules`` and ``hinges``.
    ``factors`` names the factor columns in the designs' order, so that
    ``runs.groupby(list(frames.factors))`` groups by condition.
    """

    source: str
    """The database's URL, any password hidden."""
    runs: pd.DataFrame
    generations: pd.DataFrame
    robots: pd.DataFrame
    factors: tuple[str, ...]


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return pandas


def load(
    url: str | URL | None = None,
    *,
    run_ids: Sequence[int] | None = None,
    study_id: int | None = None,
    genomes: bool = False,
) -> Frames:
    """The database at ``url`` (``None``: ``$ROBOFARM_DATABASE_URL``, else the default
    file, as every robofarm command resolves it) as frames: every run, or the runs
    ``run_ids``, or those of the study ``study_id`` (both: the study's runs among them).

    ``genomes=True`` adds the robots' ``genome`` (the stored JSON text, verbatim, for
    ``robofarm.robot.loads``) and its ``modules`` and ``hinges`` as the paper counts them
    (``robot.size``: the core included, the mirrored ``sides`` subtree twice; not named
    ``size``, which pandas' frames and rows already use for their length). Parsing every
    genome costs about 0.1 ms a robot, minutes for a whole study, so it is asked for.

    Raises ``ValueError`` naming the URL for a database that is not there, not robofarm's
    or at another schema revision, unknown run ids or study; ``ImportError`` naming the
    extra when pandas is missing.
    """
    pd = _pandas()
    parsed = _database_url(url, option="url")
    shown = _shown(parsed)
    engine = db.make_engine(parsed)
    try:
        try:
            _check_schema(engine, shown, url, option="url")
            with engine.connect() as connection:
                return _read(
                    pd,
                    _snapshot(connection),
                    shown,
                    run_ids=run_ids,
                    study_id=study_id,
                    genomes=genomes,
                )
        except OperationalError as error:
            reason = str(error.orig).strip().splitlines()[0] if error.orig else str(error)
            raise ValueError(f"url: {shown}: cannot read ({reason})") from None
    finally:
        engine.dispose()


def _snapshot(connection: Connection) -> Connection:
    """``connection`` inside one read-only snapshot of the database."""
    if connection.dialect.name == "postgresql":
        return connection.execution_options(
            isolation_level="REPEATABLE READ", postgresql_readonly=True
        )
    # pysqlite begins no transaction for a SELECT: each would see the newest commit.
    connection.exec_driver_sql("BEGIN")
    return connection


def _read(
    pd: Any,
    connection: Connection,
    shown: str,
    *,
    run_ids: Sequence[int] | None,
    study_id: int | None,
    genomes: bool,
) -> Frames:
    runs = _runs(connection, shown, run_ids=run_ids, study_id=study_id)
    ids = [int(row["id"]) for row in runs]
    designs = _designs(connection, {row["study_id"] for row in runs})
    factors = _factor_keys(designs.values())
    selection = None if run_ids is None and study_id is None else ids

    stats = select(*db.GenerationStat.__table__.columns)
    stats = _only(stats, db.GenerationStat.run_id, selection).order_by(
        db.GenerationStat.run_id, db.GenerationStat.generation
    )
    generations = pd.DataFrame.from_records(
        [row._asdict() for row in connection.execute(stats)], columns=GENERATION_COLUMNS
    )
    return Frames(
        source=shown,
        runs=_runs_frame(pd, runs, designs, factors),
        generations=generations,
        robots=_robots_frame(pd, connection, selection, genomes=genomes),
        factors=factors,
    )


def _only(stmt: Select[Any], column: Any, ids: Sequence[int] | None) -> Select[Any]:
    return stmt if ids is None else stmt.where(column.in_(ids))


def _runs(
    connection: Connection,
    shown: str,
    *,
    run_ids: Sequence[int] | None,
    study_id: int | None,
) -> list[dict[str, Any]]:
    stmt = select(*db.Run.__table__.columns).order_by(db.Run.id)
    if study_id is not None:
        found = connection.execute(select(db.Study.id).where(db.Study.id == study_id)).first()
        if found is None:
            raise ValueError(f"study_id: no study {study_id} in {shown}")
        stmt = stmt.where(db.Run.study_id == study_id)
    if run_ids is not None:
        wanted = sorted({int(i) for i in run_ids})
        stmt = stmt.where(db.Run.id.in_(wanted))
    rows = [dict(row._mapping) for row in connection.execute(stmt)]
    if run_ids is not None:
        missing = sorted(set(wanted) - {int(row["id"]) for row in rows})
        if missing:
            which = "run" if len(missing) == 1 else "runs"
            where = f"study {study_id} of {shown}" if study_id is not None else shown
            raise ValueError(f"run_ids: no {which} {', '.join(map(str, missing))} in {where}")
    return rows


def _designs(connection: Connection, ids: Iterable[int | None]) -> dict[int, dict[str, Any]]:
    wanted = sorted(i for i in ids if i is not None)
    if not wanted:
        return {}
    stmt = select(db.Study.id, db.Study.name, db.Study.design).where(db.Study.id.in_(wanted))
    return {int(i): {"name": name, **design} for i, name, design in connection.execute(stmt)}


def _factor_keys(designs: Iterable[Mapping[str, Any]]) -> tuple[str, ...]:
    from robofarm.experiments.design import factor_keys

    keys = factor_keys(list(designs))
    clash = [key for key in keys if key in RUN_COLUMNS]
    if clash:  # a design validated by robofarm.experiments.design cannot: factors are config keys
        raise ValueError(f"factors: {', '.join(clash)} would hide a column of the runs frame")
    return tuple(keys)


def _runs_frame(
    pd: Any,
    runs: Sequence[Mapping[str, Any]],
    designs: Mapping[int, Mapping[str, Any]],
    factors: Sequence[str],
) -> Any:
    configs = [flatten_config(row["config"]) for row in runs]
    keys = config_order({key for config in configs for key in config})
    records = []
    for row, config in zip(runs, configs, strict=True):
        design = designs.get(row["study_id"]) if row["study_id"] is not None else None
        own = {item["name"] for item in design.get("factors", [])} if design else set()
        record = {name: row[name] for name in RUN_COLUMNS if name not in ("run_id", "study")}
        record["run_id"] = row["id"]
        record["study"] = design["name"] if design else None
        record.update({key: config.get(key) if key in own else None for key in factors})
        record.update({CONFIG_PREFIX + key: config.get(key) for key in keys})
        records.append(record)
    values = [*factors, *(CONFIG_PREFIX + key for key in keys)]
    frame = pd.DataFrame.from_records(records, columns=[*RUN_COLUMNS, *values])
    for name in values:  # a level 30 beside a run without it stays 30, not 30.0
        column = [record[name] for record in records if record[name] is not None]
        if 0 < len(column) < len(records) and all(_is_int(value) for value in column):
            frame[name] = frame[name].astype("Int64")
    return _nullable_integers(frame)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _robots_frame(
    pd: Any, connection: Connection, ids: Sequence[int] | None, *, genomes: bool
) -> Any:
    columns = [db.Robot.__table__.columns[name] for name in ROBOT_COLUMNS]
    if genomes:
        columns.append(db.Robot.genome)
    stmt = _only(select(*columns), db.Robot.run_id, ids).order_by(
        db.Robot.run_id, db.Robot.robot_id
    )
    records = []
    for row in connection.execute(stmt):
        record = row._asdict()
        params = record["learned_params"]
        record["learned_params"] = None if params is None else [float(p) for p in params]
        if genomes:
            record.update(_genome_counts(record["genome"]))
        records.append(record)
    names = [*ROBOT_COLUMNS, *(("genome", "modules", "hinges") if genomes else ())]
    return _nullable_integers(pd.DataFrame.from_records(records, columns=names))


def _genome_counts(text: str) -> dict[str, int | None]:
    """The genome's modules and hinges as the paper counts them; None for a text that does
    not parse (a database written by hand), which must not cost the whole frame."""
    from robofarm.robot import GenomeError, genome_hinge_count, genome_size, loads

    try:
        genome = loads(text)
    except GenomeError:
        return {"modules": None, "hinges": None}
    return {"modules": genome_size(genome), "hinges": genome_hinge_count(genome)}


def _nullable_integers(frame: Any) -> Any:
    for name in (*_NULLABLE_INTEGERS, "modules", "hinges"):
        if name in frame.columns:
            frame[name] = frame[name].astype("Int64")
    return frame
