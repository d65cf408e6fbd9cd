"""one step record per (zone, step time)

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-25

A BMS gateway retrying a step after a timeout used to be served and recorded again. The service now
answers a repeated (zone, timestamp) with its first answer (service.actions.replay) and records the step
once; this unique index makes that hold across replicas (the recorder's insert skips a conflicting row).
Duplicates already stored (retries recorded before this revision) are removed first, keeping each step's
first record (the lowest id); the downgrade drops the index and cannot bring them back.
"""

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.execute(
        sa.text(
            "DELETE FROM action_steps WHERE id NOT IN "
            "(SELECT first_id FROM (SELECT MIN(id) AS first_id FROM action_steps GROUP BY zone_id, t) AS firsts)"
        )
    )
    op.create_index("uq_action_steps_zone_id_t", "action_steps", ["zone_id", "t"], unique=True)


def downgrade() -> None:
    op.drop_index("uq_action_steps_zone_id_t", table_name="action_steps")
