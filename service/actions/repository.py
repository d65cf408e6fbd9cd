"""SQL of the actions domain: batched step-record inserts, step-record reads, the distrust write."""

from __future__ import annotations

from typing import Any, cast

from sqlalchemy import Engine, Table, insert, select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, Zone, utcnow


def insert_steps(engine: Engine, rows: list[dict[str, Any]]) -> None:
    with engine.begin() as conn:
        conn.execute(insert(cast(Table, ActionStep.__table__)), rows)


def steps(
    session: Session, zone_id: str, t_from: float | None, t_to: float | None, after_id: int | None, limit: int
) -> list[ActionStep]:
    """A zone's step records in insertion order, filtered by step time to the half-open window
    [t_from, t_to) (tiled windows, a day midnight to midnight, count each step once), after a cursor id."""
    q = select(ActionStep).where(ActionStep.zone_id == zone_id)
    if t_from is not None:
        q = q.where(ActionStep.t >= t_from)
    if t_to is not None:
        q = q.where(ActionStep.t < t_to)
    if after_id is not None:
        q = q.where(ActionStep.id > after_id)
    return list(session.scalars(q.order_by(ActionStep.id).limit(limit)))


def served_between(
    session: Session, zone_id: str, t0: float, t1: float
) -> list[tuple[float, dict[str, float]]]:
    """(step time, served setpoints) of a zone's stored steps with t0 <= t <= t1, in time order."""
    q = (
        select(ActionStep.t, ActionStep.action)
        .where(ActionStep.zone_id == zone_id, ActionStep.t >= t0, ActionStep.t <= t1)
        .order_by(ActionStep.t)
    )
    return [(float(t), dict(a or {})) for t, a in session.execute(q)]


def mark_distrusted(engine: Engine, zone_id: str, version: int, share: float, reason: str) -> bool:
    """Set the zone's distrust flag unless the zone changed since ``version`` (a re-enable or a new
    revision won the race) or it is already set; records the event. True when it was set."""
    now = utcnow()
    with engine.begin() as conn:
        res = conn.execute(
            update(Zone)
            .where(Zone.id == zone_id, Zone.version == version, Zone.policy_distrusted_at.is_(None))
            .values(policy_distrusted_at=now, policy_distrust_share=share, version=Zone.version + 1)
        )
        if res.rowcount == 0:
            return False
        conn.execute(
            insert(PolicyTrustEvent).values(
                zone_id=zone_id,
                event="distrusted",
                actor="safety-layer",
                reason=reason,
                fallback_share=share,
                created_at=now,
            )
        )
    return True
