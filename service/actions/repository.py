"""SQL of the actions domain: batched step-record inserts, step-record reads, the trust-change write."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any, cast

from sqlalchemy import Engine, Table, insert, select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, Zone, utcnow

if TYPE_CHECKING:
    from service.actions.safety.trust import TrustChange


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


def apply_trust_change(engine: Engine, zone_id: str, version: int, change: TrustChange, reason: str) -> bool:
    """Write a trust change of the safety layer (:class:`service.actions.safety.distrust.TrustChange`) to
    the zone row unless the zone changed since ``version`` (a re-enable or a new revision won the race);
    records the event. True when it was written."""
    now = utcnow()
    at = None if change.probation_at is None else datetime.fromtimestamp(change.probation_at, UTC)
    values: dict[str, Any] = {"policy_probation_at": at, "policy_probation_count": change.probation_count}
    if change.event == "distrusted":
        values.update(
            policy_distrusted_at=datetime.fromtimestamp(change.at, UTC), policy_distrust_share=change.share
        )
    else:  # probation (the policy serves again) or restored
        values.update(policy_distrusted_at=None, policy_distrust_share=None)
    with engine.begin() as conn:
        res = conn.execute(
            update(Zone)
            .where(Zone.id == zone_id, Zone.version == version)
            .values(**values, version=Zone.version + 1)
        )
        if res.rowcount == 0:
            return False
        conn.execute(
            insert(PolicyTrustEvent).values(
                zone_id=zone_id,
                event=str(change.event),
                actor="safety-layer",
                reason=reason,
                fallback_share=change.share,
                created_at=now,
            )
        )
    return True
