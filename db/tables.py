"""The schema's shared parts in SQLAlchemy Core: the metadata and its naming convention,
the status vocabularies, the JSON type, and the two tables a listing reads (``runs`` and
``generation_stats``).

They are Core ``Table`` objects, which ``db.models`` maps (``__table__``), rather than
declarative columns, so that ``robofarm runs`` reads them (``db.listing``) without
importing SQLAlchemy's ORM or the other models: a third of its time before.
"""

from __future__ import annotations

from typing import Any, Final

from sqlalchemy import (
    BigInteger,
    CheckConstraint,
    Column,
    Double,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    text,
)
from sqlalchemy.engine import Dialect
from sqlalchemy.types import JSON, TypeDecorator, TypeEngine

from robofarm.db.types import UTCDateTime, utcnow

__all__ = [
    "JOB_KINDS",
    "JOB_STATUSES",
    "JOB_TASK_STATUSES",
    "METADATA",
    "NAMING_CONVENTION",
    "ROBOT_STATUSES",
    "RUN_STATUSES",
    "TERMINAL_RUN_STATUSES",
    "ConfigJSON",
    "generation_stats",
    "in_list",
    "runs",
]

RUN_STATUSES: Final = ("queued", "running", "finished", "failed", "cancelled")
TERMINAL_RUN_STATUSES: Final = ("finished", "failed", "cancelled")
ROBOT_STATUSES: Final = ("pending", "done", "failed")
JOB_STATUSES: Final = RUN_STATUSES
JOB_TASK_STATUSES: Final = ROBOT_STATUSES
JOB_KINDS: Final = ("posthoc", "budget")
"""What a job may be: ``posthoc`` (more learning for a population) or ``budget`` (the
learning-budget study, ``robofarm budget-study``); checked in code, not by a CHECK
constraint, so that a new kind needs no migration."""

NAMING_CONVENTION: Final = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_N_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}
"""Deterministic constraint names, so migrations can refer to them on both databases."""

METADATA: Final = MetaData(naming_convention=NAMING_CONVENTION)


class ConfigJSON(TypeDecorator[Any]):
    """JSON, and JSONB on PostgreSQL (for ``config @> ...`` queries of docs/schema.md).

    The variant is chosen per dialect when a connection first needs it, not written as
    ``JSON().with_variant(JSONB(), ...)``: importing SQLAlchemy's PostgreSQL dialect, with
    its asyncio drivers, is a sixteenth of ``robofarm runs`` on SQLite, which never uses it.
    """

    impl = JSON
    cache_ok = True

    def load_dialect_impl(self, dialect: Dialect) -> TypeEngine[Any]:
        if dialect.name == "postgresql":
            from sqlalchemy.dialects.postgresql import JSONB

            return dialect.type_descriptor(JSONB())
        return dialect.type_descriptor(JSON())


def in_list(values: tuple[str, ...]) -> str:
    """``'a', 'b'``: the body of a CHECK constraint's ``IN (...)``."""
    return ", ".join(f"'{value}'" for value in values)


runs: Final = Table(
    "runs",
    METADATA,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("name", String(200)),
    Column("config", ConfigJSON, nullable=False),
    Column("seed", BigInteger, nullable=False),
    Column("status", String(16), nullable=False, default="queued", server_default="queued"),
    Column("created_at", UTCDateTime, nullable=False, default=utcnow),
    Column("started_at", UTCDateTime),
    Column("finished_at", UTCDateTime),
    Column("updated_at", UTCDateTime, nullable=False, default=utcnow, onupdate=utcnow),
    Column("lease_owner", String(200)),
    Column("lease_expires_at", UTCDateTime),
    Column("generation", Integer, nullable=False, default=-1, server_default=text("-1")),
    Column("evaluations", BigInteger, nullable=False, default=0, server_default=text("0")),
    Column("error", Text),
    # Deliberately not a foreign key (see revision 0003): a run outlives its study.
    Column("study_id", Integer),
    Column("condition", String(200)),
    # The software that simulates it (``worker.stack``; revision 0005): null before then.
    Column("stack", ConfigJSON),
    Column("fingerprint", String(32)),
    # Why the run makes no progress now (no node has its physics); null while it does.
    Column("waiting", Text),
    CheckConstraint(f"status IN ({in_list(RUN_STATUSES)})", name="status"),
    Index(None, "status"),
    Index(None, "study_id"),
)
"""One evolutionary run (``db.models.Run``)."""

generation_stats: Final = Table(
    "generation_stats",
    METADATA,
    Column(
        "run_id",
        Integer,
        ForeignKey("runs.id", ondelete="CASCADE"),
        primary_key=True,
    ),
    Column("generation", Integer, primary_key=True),
    Column("best", Double, nullable=False),
    Column("mean", Double, nullable=False),
    Column("std", Double, nullable=False),
    Column("best_so_far", Double, nullable=False),
    Column("diversity", Double),
    Column("diversity_paper", Double),
    Column("evaluations", BigInteger, nullable=False),
    Column("wall_seconds", Double, nullable=False),
    Column("created_at", UTCDateTime, nullable=False, default=utcnow),
)
"""Fitness statistics of one generation's population (``db.models.GenerationStat``)."""
