"""SQL of the actions domain: batched step-record inserts, step-record reads."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Engine, insert, select
from sqlalchemy.orm import Session

from service.db.models import ActionStep


def insert_steps(engine: Engine, rows: list[dict[str, Any]]) -> None:
    with engine.begin() as conn:
        conn.execute(insert(ActionStep.__table__), rows)


def steps(
    session: Session, zone_id: str, t_from: float | None, t_to: float | None, after_id: int | None, limit: int
) -> list[ActionStep]:
    """A zone's step records in insertion order, filtered by step time, after a cursor id."""
    q = select(ActionStep).where(ActionStep.zone_id == zone_id)
    if t_from is not None:
        q = q.where(ActionStep.t >= t_from)
    if t_to is not None:
        q = q.where(ActionStep.t <= t_to)
    if after_id is not None:
        q = q.where(ActionStep.id > after_id)
    return list(session.scalars(q.order_by(ActionStep.id).limit(limit)))
