"""the CRAC fan's measured power in the online heat balance

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-23

Each bucket gains the sum of the `crac_fan_power` readings (kW) over its heat-balance samples and their
count: where a site meters its cooling unit's fans, the fit uses their measured heat instead of the assumed
specific fan heat (service.telemetry.mu_vector). Existing buckets get zeros (no readings) and keep every
value they had.
"""

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("telemetry_aggregates") as batch:
        batch.add_column(sa.Column("coil_fan_power_n", sa.Integer(), nullable=False, server_default="0"))
        batch.add_column(sa.Column("coil_fan_power_sum", sa.Float(), nullable=False, server_default="0"))


def downgrade() -> None:
    with op.batch_alter_table("telemetry_aggregates") as batch:
        batch.drop_column("coil_fan_power_sum")
        batch.drop_column("coil_fan_power_n")
