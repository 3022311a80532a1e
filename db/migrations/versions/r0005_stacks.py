"""The software that simulates each run, job and robot.

* ``runs.stack``, ``jobs.stack``: the stack recorded when the run or job was created
  (``robofarm.worker.stack.Stack.as_dict``: robofarm's version and revision, Python, the
  physics packages, the native filter, the platform, and the fingerprint of the parts that
  set a trial's numbers); ``runs.fingerprint``, ``jobs.fingerprint``: that fingerprint, for
  queries.
* ``runs.waiting``, ``jobs.waiting``: why a run or job makes no progress now (no node of
  the farm has its physics), in one line; null while it progresses.
* ``robots.fingerprint``, ``job_tasks.fingerprint``: the fingerprint of the node that
  evaluated the robot or task.

Rows recorded before have nulls everywhere: their stack is unknown (shown so), and they
are resumed and rechecked as before.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-22
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _json() -> sa.types.TypeEngine[Any]:
    return sa.JSON().with_variant(postgresql.JSONB(astext_type=sa.Text()), "postgresql")


def upgrade() -> None:
    for table in ("runs", "jobs"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("stack", _json(), nullable=True))
            batch.add_column(sa.Column("fingerprint", sa.String(length=32), nullable=True))
            batch.add_column(sa.Column("waiting", sa.Text(), nullable=True))
    for table in ("robots", "job_tasks"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("fingerprint", sa.String(length=32), nullable=True))


def downgrade() -> None:
    for table in ("robots", "job_tasks"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("fingerprint")
    for table in ("runs", "jobs"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("waiting")
            batch.drop_column("fingerprint")
            batch.drop_column("stack")
