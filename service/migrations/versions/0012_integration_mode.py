"""zone integration mode: direct (the service writes the airflow) or supervisory (the site's fan loop)

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-25
"""

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.add_column(sa.Column("integration", sa.String(16), nullable=False, server_default="direct"))


def downgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.drop_column("integration")
