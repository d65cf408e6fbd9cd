"""zone time zone and archiving, zone events (audit), meters and setpoint validity in step records

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

from service.db.models import UTCDateTime

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as batch:
        batch.add_column(sa.Column("time_zone", sa.String(64), nullable=False, server_default="UTC"))
        batch.add_column(sa.Column("archived_at", UTCDateTime(), nullable=True))
        batch.add_column(sa.Column("archived_by", sa.String(100), nullable=True))
    with op.batch_alter_table("action_steps") as batch:
        batch.add_column(sa.Column("meters", sa.JSON(), nullable=True))
        batch.add_column(sa.Column("valid_until", sa.Float(), nullable=True))
    op.create_table(
        "zone_events",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("zone_id", sa.String(64), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("actor", sa.String(100), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("at", UTCDateTime(), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_zone_events"),
    )
    op.create_index("ix_zone_events_zone_id", "zone_events", ["zone_id"])


def downgrade() -> None:
    op.drop_index("ix_zone_events_zone_id", table_name="zone_events")
    op.drop_table("zone_events")
    with op.batch_alter_table("action_steps") as batch:
        batch.drop_column("valid_until")
        batch.drop_column("meters")
    with op.batch_alter_table("zones") as batch:
        batch.drop_column("archived_by")
        batch.drop_column("archived_at")
        batch.drop_column("time_zone")
