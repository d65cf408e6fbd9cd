"""SQL of the actions domain: batched step-record inserts, step-record reads, the distrust write."""

from __future__ import annotations

from typing import Any, cast

from sqlalchemy import Connection, Engine, Insert, Table, insert, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, Zone, utcnow

_STEPS = cast(Table, ActionStep.__table__)
_ZONES = cast(Table, Zone.__table__)
_IN_CHUNK = 500


def _insert_once(dialect: str) -> Insert:
    """INSERT that skips a step already recorded (the unique (zone_id, t): a retry served by another
    replica, or a write retried after its commit was lost)."""
    if dialect == "postgresql":
        return postgresql.insert(_STEPS).on_conflict_do_nothing(index_elements=["zone_id", "t"])
    if dialect == "sqlite":
        return sqlite.insert(_STEPS).on_conflict_do_nothing(index_elements=["zone_id", "t"])
    return insert(_STEPS)  # pragma: no cover - the service runs on SQLite or PostgreSQL


def _live_zones(conn: Connection, zone_ids: list[str]) -> set[str]:
    """Which of these zones are live, locked against a concurrent archive until this transaction ends
    (PostgreSQL: FOR SHARE waits for an archive in flight and then sees it; SQLite: the write lock is held)."""
    live: set[str] = set()
    for i in range(0, len(zone_ids), _IN_CHUNK):
        q = select(_ZONES.c.id).where(
            _ZONES.c.id.in_(zone_ids[i : i + _IN_CHUNK]), _ZONES.c.archived_at.is_(None)
        )
        if conn.dialect.name == "postgresql":
            q = q.with_for_update(read=True)
        live.update(conn.execute(q).scalars())
    return live


def insert_steps(engine: Engine, rows: list[dict[str, Any]]) -> int:
    """Insert step records, in one transaction that first checks their zones are live: a record of a zone
    archived meanwhile (by any replica) is dropped, so none lands after the archive's purge; a step already
    recorded is skipped. Returns how many rows were offered for insert (live zones)."""
    ids = sorted({r["zone_id"] for r in rows})
    with engine.begin() as conn:
        if conn.dialect.name == "sqlite":
            conn.exec_driver_sql("BEGIN IMMEDIATE")  # the write lock before the check, not at the insert
        live = _live_zones(conn, ids)
        keep = rows if len(live) == len(ids) else [r for r in rows if r["zone_id"] in live]
        if keep:
            conn.execute(_insert_once(conn.dialect.name), keep)
    return len(keep)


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
