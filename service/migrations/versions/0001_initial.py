"""initial schema: api keys, zones, policies, spec revisions, telemetry aggregates, action steps

Revision ID: 0001
Revises:
Create Date: 2025-01-01
"""

import sqlalchemy as sa
from alembic import op

from service.db.models import BigId, UTCDateTime

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "api_keys",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("role", sa.String(20), nullable=False),
        sa.Column("key_hash", sa.String(64), nullable=False),
        sa.Column("key_prefix", sa.String(16), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("revoked_at", UTCDateTime(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_api_keys"),
        sa.UniqueConstraint("key_hash", name="uq_api_keys_key_hash"),
    )
    op.create_table(
        "zones",
        sa.Column("id", sa.String(64), nullable=False),
        sa.Column("family", sa.String(32), nullable=False),
        sa.Column("title", sa.String(200), nullable=False),
        sa.Column("auto_mu", sa.Boolean(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("created_by", sa.String(100), nullable=False),
        sa.Column("updated_at", UTCDateTime(), nullable=False),
        sa.Column("active_spec_id", sa.Integer(), nullable=True),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("revision_seq", sa.Integer(), nullable=False),
        sa.Column("mu_estimate", sa.Float(), nullable=True),
        sa.Column("mu_estimate_time", sa.Float(), nullable=True),
        sa.Column("mu_pending_since", sa.Float(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_zones"),
    )
    op.create_table(
        "policies",
        sa.Column("id", sa.String(32), nullable=False),
        sa.Column("family", sa.String(32), nullable=False),
        sa.Column("artefact_version", sa.String(100), nullable=False),
        sa.Column("artefact_hash", sa.String(64), nullable=False),
        sa.Column("weights_hash", sa.String(64), nullable=False),
        sa.Column("n_params", sa.Integer(), nullable=False),
        sa.Column("mu", sa.JSON(), nullable=False),
        sa.Column("psi", sa.JSON(), nullable=False),
        sa.Column("generation_us", sa.Float(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_policies"),
    )
    op.create_table(
        "spec_revisions",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("zone_id", sa.String(64), nullable=False),
        sa.Column("revision", sa.Integer(), nullable=False),
        sa.Column("family", sa.String(32), nullable=False),
        sa.Column("mu", sa.JSON(), nullable=False),
        sa.Column("psi", sa.JSON(), nullable=False),
        sa.Column("source", sa.String(16), nullable=False),
        sa.Column("actor", sa.String(100), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("extrapolated", sa.Boolean(), nullable=False),
        sa.Column("envelope_violations", sa.JSON(), nullable=False),
        sa.Column("policy_id", sa.String(32), nullable=False),
        sa.Column("generation_us", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(
            ["zone_id"], ["zones.id"], name="fk_spec_revisions_zone_id_zones", ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(["policy_id"], ["policies.id"], name="fk_spec_revisions_policy_id_policies"),
        sa.PrimaryKeyConstraint("id", name="pk_spec_revisions"),
        sa.UniqueConstraint("zone_id", "revision", name="uq_spec_revisions_zone_revision"),
    )
    op.create_index("ix_spec_revisions_zone_id", "spec_revisions", ["zone_id"])
    op.create_table(
        "telemetry_aggregates",
        sa.Column("id", BigId, autoincrement=True, nullable=False),
        sa.Column("zone_id", sa.String(64), nullable=False),
        sa.Column("bucket_start", sa.Float(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("it_power_sum", sa.Float(), nullable=False),
        sa.Column("it_power_min", sa.Float(), nullable=False),
        sa.Column("it_power_max", sa.Float(), nullable=False),
        sa.Column("utilisation_sum", sa.Float(), nullable=False),
        sa.Column("per_unit_power_sum", sa.Float(), nullable=False),
        sa.Column("extra_sums", sa.JSON(), nullable=False),
        sa.Column("updated_at", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(
            ["zone_id"], ["zones.id"], name="fk_telemetry_aggregates_zone_id_zones", ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name="pk_telemetry_aggregates"),
        sa.UniqueConstraint("zone_id", "bucket_start", name="uq_telemetry_aggregates_bucket"),
    )
    op.create_table(
        "action_steps",
        sa.Column("id", BigId, autoincrement=True, nullable=False),
        sa.Column("zone_id", sa.String(64), nullable=False),
        sa.Column("t", sa.Float(), nullable=False),
        sa.Column("received_at", sa.Float(), nullable=False),
        sa.Column("spec_id", sa.Integer(), nullable=True),
        sa.Column("policy_id", sa.String(32), nullable=True),
        sa.Column("mode", sa.String(16), nullable=False),
        sa.Column("reasons", sa.String(400), nullable=False),
        sa.Column("temperature_violation", sa.Float(), nullable=True),
        sa.Column("humidity_violation", sa.Float(), nullable=True),
        sa.Column("observation", sa.JSON(), nullable=False),
        sa.Column("action", sa.JSON(), nullable=False),
        sa.Column("compute_us", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_action_steps"),
    )
    op.create_index("ix_action_steps_zone_id_id", "action_steps", ["zone_id", "id"])


def downgrade() -> None:
    op.drop_table("action_steps")
    op.drop_table("telemetry_aggregates")
    op.drop_table("spec_revisions")
    op.drop_table("policies")
    op.drop_table("zones")
    op.drop_table("api_keys")
