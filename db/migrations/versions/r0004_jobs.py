"""Jobs: batches of robot learning tasks beside the runs (post-hoc learning, later budget
studies), each task's result and every sample.

* ``jobs``: one row per job, its kind, config and seed, a lease and status as a run's, and
  the run or study it was made from.
* ``job_tasks``: (job, idx) -> genome, x0 (NULL: the genome's own parameters), budget,
  seed, the source robot and its recorded fitness, then the result.
* ``job_samples``: every sample of every task, as ``samples`` for runs.

Only new tables: no run, robot or sample row changes, and the downgrade drops them whole.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_STATUSES = "'queued', 'running', 'finished', 'failed', 'cancelled'"


def upgrade() -> None:
    op.create_table(
        "jobs",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=True),
        sa.Column(
            "config",
            sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql"),
            nullable=False,
        ),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(length=16), server_default="queued", nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("lease_owner", sa.String(length=200), nullable=True),
        sa.Column("lease_expires_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("source_run_id", sa.Integer(), nullable=True),
        sa.Column("source_study_id", sa.Integer(), nullable=True),
        sa.CheckConstraint(f"status IN ({_STATUSES})", name=op.f("ck_jobs_status")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_jobs")),
    )
    op.create_index(op.f("ix_jobs_status"), "jobs", ["status"], unique=False)
    op.create_table(
        "job_tasks",
        sa.Column("job_id", sa.Integer(), nullable=False),
        sa.Column("idx", sa.Integer(), autoincrement=False, nullable=False),
        sa.Column("source_run_id", sa.Integer(), nullable=True),
        sa.Column("source_robot_id", sa.Integer(), nullable=True),
        sa.Column("source_generation", sa.Integer(), nullable=True),
        sa.Column("genome", sa.Text(), nullable=False),
        sa.Column("x0", sa.JSON(none_as_null=True), nullable=True),
        sa.Column("budget", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("fitness_before", sa.Double(), nullable=True),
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
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint(
            "status IN ('pending', 'done', 'failed')", name=op.f("ck_job_tasks_status")
        ),
        sa.ForeignKeyConstraint(
            ["job_id"], ["jobs.id"], name=op.f("fk_job_tasks_job_id_jobs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("job_id", "idx", name=op.f("pk_job_tasks")),
    )
    op.create_index(
        op.f("ix_job_tasks_job_id_status"), "job_tasks", ["job_id", "status"], unique=False
    )
    op.create_index(
        op.f("ix_job_tasks_source_run_id_source_robot_id"),
        "job_tasks",
        ["source_run_id", "source_robot_id"],
        unique=False,
    )
    op.create_table(
        "job_samples",
        sa.Column("job_id", sa.Integer(), nullable=False),
        sa.Column("task_idx", sa.Integer(), nullable=False),
        sa.Column("idx", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.Column("zeroed_by", sa.String(length=16), nullable=True),
        sa.ForeignKeyConstraint(
            ["job_id", "task_idx"],
            ["job_tasks.job_id", "job_tasks.idx"],
            name=op.f("fk_job_samples_job_id_task_idx_job_tasks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("job_id", "task_idx", "idx", name=op.f("pk_job_samples")),
    )


def downgrade() -> None:
    op.drop_table("job_samples")
    op.drop_index(op.f("ix_job_tasks_source_run_id_source_robot_id"), table_name="job_tasks")
    op.drop_index(op.f("ix_job_tasks_job_id_status"), table_name="job_tasks")
    op.drop_table("job_tasks")
    op.drop_index(op.f("ix_jobs_status"), table_name="jobs")
    op.drop_table("jobs")
