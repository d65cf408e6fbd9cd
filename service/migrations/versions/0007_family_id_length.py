"""family ids up to 64 characters: site artefacts are '<base>@<site>' (site id up to 40 characters)

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16

SQLite does not enforce VARCHAR lengths, so only other backends (PostgreSQL) alter the columns; widening a
varchar there is a catalogue change (no table rewrite).
"""

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

TABLES = ("zones", "policies", "spec_revisions")


def upgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        return
    for table in TABLES:
        op.alter_column(
            table, "family", type_=sa.String(64), existing_type=sa.String(32), existing_nullable=False
        )


def downgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        return
    for table in TABLES:  # fails while a site family id longer than 32 characters is stored
        op.alter_column(
            table, "family", type_=sa.String(32), existing_type=sa.String(64), existing_nullable=False
        )
