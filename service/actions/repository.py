"""SQL of the actions domain: batched step-record inserts."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine, insert

from service.db.models import ActionStep


def insert_steps(engine: Engine, rows: list[dict[str, Any]]) -> None:
    with engine.begin() as conn:
        conn.execute(insert(ActionStep.__table__), rows)
