"""The paper's diversity per generation, which rule zeroed a sample, and v1 physics names.

* ``generation_stats.diversity_paper``: the paper's top-down tree edit distance, stored
  beside ``diversity`` (zss), because the paper's figures report the former.
* ``samples.zeroed_by``: the fitness rule that set a sample to 0 (``fall``, ``outliers``,
  ``unstable``) or null.
* Data: the presets named ``paper`` and ``fast`` now simulate the paper's own model. Runs
  recorded before ran robofarm's first model and counted their budget strictly, so their
  configs are rewritten to say so (``physics`` ``paper`` -> ``paper-v1``, ``fast`` ->
  ``fast-v1``; ``budget_rule`` ``strict``) and resuming or rechecking them keeps what they
  ran. The rows are read and written back in Python so that one code path serves SQLite's
  JSON text and PostgreSQL's JSONB alike.

Downgrade maps the names back and drops ``budget_rule: strict``; a run created after the
upgrade with the new ``paper``/``fast`` then reads as a v1 run, which 0001's code is.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_V1_PHYSICS = {"paper": "paper-v1", "fast": "fast-v1"}

# The runs table as this revision knows it (not db.models, which will move on).
_runs = sa.table(
    "runs",
    sa.column("id", sa.Integer()),
    sa.column(
        "config", sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql")
    ),
)


def upgrade_config(config: dict[str, Any]) -> dict[str, Any]:
    """A run config recorded under 0001, as 0002 names what it ran."""
    new = dict(config)
    physics = new.get("physics")
    if isinstance(physics, str) and physics in _V1_PHYSICS:
        new["physics"] = _V1_PHYSICS[physics]
    new.setdefault("budget_rule", "strict")
    return new


def downgrade_config(config: dict[str, Any]) -> dict[str, Any]:
    new = dict(config)
    back = {v: k for k, v in _V1_PHYSICS.items()}
    physics = new.get("physics")
    if isinstance(physics, str) and physics in back:
        new["physics"] = back[physics]
    if new.get("budget_rule") == "strict":
        del new["budget_rule"]
    return new


def _rewrite_configs(change: Callable[[dict[str, Any]], dict[str, Any]]) -> None:
    connection = op.get_bind()
    rows = connection.execute(sa.select(_runs.c.id, _runs.c.config)).all()
    updates = []
    for run_id, config in rows:
        if not isinstance(config, dict):  # not a robofarm config; nothing to rename
            continue
        new = change(config)
        if new != config:
            updates.append({"run": run_id, "new": new})
    if updates:
        statement = (
            _runs.update()
            .where(_runs.c.id == sa.bindparam("run"))
            .values(config=sa.bindparam("new"))
        )
        connection.execute(statement, updates)


def upgrade() -> None:
    op.add_column("generation_stats", sa.Column("diversity_paper", sa.Double(), nullable=True))
    op.add_column("samples", sa.Column("zeroed_by", sa.String(length=16), nullable=True))
    _rewrite_configs(upgrade_config)


def downgrade() -> None:
    _rewrite_configs(downgrade_config)
    # batch: SQLite drops a column by copying the table
    with op.batch_alter_table("samples") as batch:
        batch.drop_column("zeroed_by")
    with op.batch_alter_table("generation_stats") as batch:
        batch.drop_column("diversity_paper")
