"""Initial schema: runs, robots, population, generation_stats, samples.

Written out in full (not imported from ``db.models``) so that this revision keeps creating
the same schema however the models evolve; later changes get their own revisions.

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _timestamp(name: str, *, nullable: bool) -> sa.Column[object]:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def upgrade() -> None:
    op.create_table(
        "runs",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("name", sa.String(length=200), nullable=True),
        sa.Column(
            "config",
            sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql"),
            nullable=False,
        ),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(length=16), server_default="queued", nullable=False),
        _timestamp("created_at", nullable=False),
        _timestamp("started_at", nullable=True),
        _timestamp("finished_at", nullable=True),
        _timestamp("updated_at", nullable=False),
        sa.Column("lease_owner", sa.String(length=200), nullable=True),
        _timestamp("lease_expires_at", nullable=True),
        sa.Column("generation", sa.Integer(), server_default=sa.text("-1"), nullable=False),
        sa.Column("evaluations", sa.BigInteger(), server_default=sa.text("0"), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.CheckConstraint(
            "status IN ('queued', 'running', 'finished', 'failed', 'cancelled')",
            name=op.f("ck_runs_status"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_runs")),
    )
    op.create_index(op.f("ix_runs_status"), "runs", ["status"], unique=False)

    op.create_table(
        "robots",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("robot_id", sa.Integer(), autoincrement=False, nullable=False),
        sa.Column("parent_id", sa.Integer(), nullable=True),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("genome", sa.Text(), nullable=False),
        sa.Column("status", sa.String(length=16), server_default="pending", nullable=False),
        sa.Column("fitness", sa.Double(), nullable=True),
        sa.Column("learned_params", sa.JSON(none_as_null=True), nullable=True),
        sa.Column("evaluations", sa.Integer(), nullable=True),
        sa.Column("unstable_samples", sa.Integer(), server_default=sa.text("0"), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("simulation_seconds", sa.Double(), nullable=True),
        sa.Column("optimizer_seconds", sa.Double(), nullable=True),
        sa.Column("wall_seconds", sa.Double(), nullable=True),
        sa.Column("node", sa.String(length=255), nullable=True),
        _timestamp("created_at", nullable=False),
        _timestamp("finished_at", nullable=True),
        sa.CheckConstraint(
            "status IN ('pending', 'done', 'failed')", name=op.f("ck_robots_status")
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_robots_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("run_id", "robot_id", name=op.f("pk_robots")),
    )
    op.create_index(op.f("ix_robots_run_id_fitness"), "robots", ["run_id", "fitness"])
    op.create_index(op.f("ix_robots_run_id_generation"), "robots", ["run_id", "generation"])
    op.create_index(op.f("ix_robots_run_id_status"), "robots", ["run_id", "status"])

    op.create_table(
        "population",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("robot_id", sa.Integer(), nullable=False),
        sa.Column("rank", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id", "robot_id"],
            ["robots.run_id", "robots.robot_id"],
            name=op.f("fk_population_run_id_robot_id_robots"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("run_id", "generation", "robot_id", name=op.f("pk_population")),
        sa.UniqueConstraint(
            "run_id", "generation", "rank", name=op.f("uq_population_run_id_generation_rank")
        ),
    )
    op.create_index(op.f("ix_population_run_id_robot_id"), "population", ["run_id", "robot_id"])

    op.create_table(
        "generation_stats",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("best", sa.Double(), nullable=False),
        sa.Column("mean", sa.Double(), nullable=False),
        sa.Column("std", sa.Double(), nullable=False),
        sa.Column("best_so_far", sa.Double(), nullable=False),
        sa.Column("diversity", sa.Double(), nullable=True),
        sa.Column("evaluations", sa.BigInteger(), nullable=False),
        sa.Column("wall_seconds", sa.Double(), nullable=False),
        _timestamp("created_at", nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"],
            ["runs.id"],
            name=op.f("fk_generation_stats_run_id_runs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("run_id", "generation", name=op.f("pk_generation_stats")),
    )

    op.create_table(
        "samples",
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("robot_id", sa.Integer(), nullable=False),
        sa.Column("idx", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id", "robot_id"],
            ["robots.run_id", "robots.robot_id"],
            name=op.f("fk_samples_run_id_robot_id_robots"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("run_id", "robot_id", "idx", name=op.f("pk_samples")),
    )


def downgrade() -> None:
    op.drop_table("samples")
    op.drop_table("generation_stats")
    op.drop_index(op.f("ix_population_run_id_robot_id"), table_name="population")
    op.drop_table("population")
    op.drop_index(op.f("ix_robots_run_id_status"), table_name="robots")
    op.drop_index(op.f("ix_robots_run_id_generation"), table_name="robots")
    op.drop_index(op.f("ix_robots_run_id_fitness"), table_name="robots")
    op.drop_table("robots")
    op.drop_index(op.f("ix_runs_status"), table_name="runs")
    op.drop_table("runs")
