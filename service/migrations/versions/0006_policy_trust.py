"""policy trust: the zone's "policy distrusted" state, the trust registry, step overrides

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""

import sqlalchemy as sa
from alembic import op

from service.db.models import UTCDateTime

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("zones") as b:
        b.add_column(sa.Column("policy_distrusted_at", UTCDateTime(), nullable=True))
        b.add_column(sa.Column("policy_distrust_share", sa.Float(), nullable=True))
    with op.batch_alter_table("action_steps") as b:
        b.add_column(sa.Column("overrides", sa.String(400), nullable=False, server_default=""))
    op.create_table(
        "policy_trust_events",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("zone_id", sa.String(64), nullable=False),
        sa.Column("event", sa.String(16), nullable=False),
        sa.Column("actor", sa.String(100), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("fallback_share", sa.Float(), nullable=True),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.ForeignKeyConstraint(
            ["zone_id"], ["zones.id"], name="fk_policy_trust_events_zone_id_zones", ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name="pk_policy_trust_events"),
    )
    op.create_index("ix_policy_trust_events_zone_id_id", "policy_trust_events", ["zone_id", "id"])


def downgrade() -> None:
    op.drop_table("policy_trust_events")
    with op.batch_alter_table("action_steps") as b:
        b.drop_column("overrides")
    with op.batch_alter_table("zones") as b:
        b.drop_column("policy_distrust_share")
        b.drop_column("policy_distrusted_at")
