"""the whole identified mu online: heat-balance sums in the telemetry buckets, the zone's mu vector

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-16

Each bucket gains the sums the online heat balance needs (service.telemetry.mu_vector) over its samples that
carried the served airflow and the zone, supply and outdoor temperatures; existing buckets get zeros (they
had none of those pairs stored) and keep every value they had. The zone row gains the latest mu vector
(JSON: estimate, standard error and status per parameter).
"""

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None

COIL_COLUMNS = (
    "coil_time_offset_sum",
    "coil_it_power_sum",
    "coil_heat_sum",
    "coil_fan_sum",
    "coil_envelope_sum",
    "coil_zone_temperature_sum",
)


def upgrade() -> None:
    with op.batch_alter_table("telemetry_aggregates") as batch:
        batch.add_column(sa.Column("coil_n", sa.Integer(), nullable=False, server_default="0"))
        for name in COIL_COLUMNS:
            batch.add_column(sa.Column(name, sa.Float(), nullable=False, server_default="0"))
    with op.batch_alter_table("zones") as batch:
        batch.add_column(sa.Column("mu_vector", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("zones") as batch:
        batch.drop_column("mu_vector")
    with op.batch_alter_table("telemetry_aggregates") as batch:
        for name in reversed(COIL_COLUMNS):
            batch.drop_column(name)
        batch.drop_column("coil_n")
