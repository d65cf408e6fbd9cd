"""spec revisions remember which earlier revision a rollback re-activated

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("spec_revisions") as batch:
        batch.add_column(sa.Column("rollback_of", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("spec_revisions") as batch:
        batch.drop_column("rollback_of")
