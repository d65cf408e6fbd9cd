"""policy probation: when a distrusted zone's policy is retried, and its failed probations

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-25
"""

import sqlalchemy as sa
from alembic import op

from service.db.models import UTCDateTime

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.add_column(sa.Column("policy_probation_at", UTCDateTime(), nullable=True))
        b.add_column(sa.Column("policy_probation_count", sa.Integer(), nullable=False, server_default="0"))


def downgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.drop_column("policy_probation_count")
        b.drop_column("policy_probation_at")
