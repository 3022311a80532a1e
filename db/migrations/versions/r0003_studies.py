"""Studies: a named design of runs (factors x levels x seeds), and each run's study and
condition.

* ``studies``: one row per study, its design (the validated TOML as JSON) kept whole so that
  a study can be shown, reported and re-created from the database alone.
* ``runs.study_id`` (NULL for a run made on its own) and ``runs.condition`` (the label of
  the factor levels it runs, e.g. ``survivor_selection=elitist, learning_budget=30``), so
  that a report groups a study's runs by design, never by what happened to differ.

``runs.study_id`` is deliberately not a foreign key (as ``robots.parent_id``): SQLite can
add and drop a plain column in place, whereas a constrained one needs the table copied,
and dropping the old ``runs`` would cascade to every robot. Deleting a study
(``db.delete_study``) leaves its runs, as runs of no study: the runs are the data.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column(
            "design",
            sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql"),
            nullable=False,
        ),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_studies")),
    )
    op.add_column("runs", sa.Column("study_id", sa.Integer(), nullable=True))
    op.add_column("runs", sa.Column("condition", sa.String(length=200), nullable=True))
    op.create_index(op.f("ix_runs_study_id"), "runs", ["study_id"], unique=False)


def downgrade() -> None:
    op.drop_index(op.f("ix_runs_study_id"), table_name="runs")
    # SQLite (>= 3.35) drops a column in place; batch mode would copy and drop ``runs``,
    # and that DROP cascades to every robot.
    op.drop_column("runs", "condition")
    op.drop_column("runs", "study_id")
    op.drop_table("studies")
