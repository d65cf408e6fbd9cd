"""zones keep the mu estimate's standard error and status and the sample time of the last telemetry revision

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as batch:
        batch.add_column(sa.Column("mu_estimate_stderr", sa.Float(), nullable=True))
        batch.add_column(sa.Column("mu_estimate_status", sa.String(32), nullable=True))
        batch.add_column(sa.Column("mu_regenerated_at", sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("zones") as batch:
        batch.drop_column("mu_regenerated_at")
        batch.drop_column("mu_estimate_status")
        batch.drop_column("mu_estimate_stderr")
