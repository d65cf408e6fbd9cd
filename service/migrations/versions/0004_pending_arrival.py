"""zones.mu_pending_arrival: when (arrival clock) a pending telemetry mu change was first seen

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.add_column(sa.Column("mu_pending_arrival", sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.drop_column("mu_pending_arrival")
