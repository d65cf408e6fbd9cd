from __future__ import annotations

from typing import Any, cast

from sqlalchemy import CursorResult, delete, func, select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, SpecRevision, TelemetryAggregate, Zone, ZoneEvent


def get(session: Session, zone_id: str, include_archived: bool = False) -> Zone | None:
    """The zone, or None if it does not exist or (unless `include_archived`) is archived."""
    zone = session.get(Zone, zone_id)
    if zone is not None and zone.archived_at is not None and not include_archived:
        return None
    return zone


def lock(session: Session, zone_id: str) -> Zone | None:
    """Take the zone's write lock for this transaction (row lock on PostgreSQL, the write lock on SQLite)
    and return the fresh row (None: no such zone, or archived); serialises concurrent spec posts and
    telemetry for one zone."""
    stmt = (
        update(Zone)
        .where(Zone.id == zone_id, Zone.archived_at.is_(None))
        .values(revision_seq=Zone.revision_seq)
    )
    res = cast("CursorResult[Any]", session.execute(stmt))
    if res.rowcount == 0:
        return None
    return session.get(Zone, zone_id, populate_existing=True)


def purge_telemetry(session: Session, zone_id: str) -> dict[str, int]:
    """Delete the zone's telemetry aggregates and step records; returns the row counts."""
    aggregates = session.execute(delete(TelemetryAggregate).where(TelemetryAggregate.zone_id == zone_id))
    steps = session.execute(delete(ActionStep).where(ActionStep.zone_id == zone_id))
    return {
        "telemetry_aggregates": cast("CursorResult[Any]", aggregates).rowcount,
        "step_records": cast("CursorResult[Any]", steps).rowcount,
    }


def add_event(session: Session, event: ZoneEvent) -> None:
    session.add(event)
    session.flush()


def events(session: Session, zone_id: str) -> list[ZoneEvent]:
    return list(session.scalars(select(ZoneEvent).where(ZoneEvent.zone_id == zone_id).order_by(ZoneEvent.id)))


def list_with_active(session: Session) -> list[tuple[Zone, SpecRevision | None]]:
    rows = session.execute(
        select(Zone, SpecRevision)
        .outerjoin(SpecRevision, SpecRevision.id == Zone.active_spec_id)
        .where(Zone.archived_at.is_(None))
        .order_by(Zone.id)
    ).all()
    return [(z, r) for z, r in rows]


def latest_step(session: Session, zone_id: str) -> ActionStep | None:
    q = select(ActionStep).where(ActionStep.zone_id == zone_id).order_by(ActionStep.id.desc()).limit(1)
    return session.scalar(q)


def last_steps(session: Session) -> list[ActionStep]:
    """Every live zone's latest step record (one grouped read over the (zone_id, id) index): at start-up
    the last-step age metric starts from the stored step, so a zone already silent is not absent."""
    newest = (
        select(func.max(ActionStep.id))
        .join(Zone, Zone.id == ActionStep.zone_id)
        .where(Zone.archived_at.is_(None))
        .group_by(ActionStep.zone_id)
    )
    return list(session.scalars(select(ActionStep).where(ActionStep.id.in_(newest))))


def add(session: Session, zone: Zone) -> None:
    session.add(zone)
    session.flush()


def trust_events(session: Session, zone_id: str, limit: int = 50) -> list[PolicyTrustEvent]:
    q = (
        select(PolicyTrustEvent)
        .where(PolicyTrustEvent.zone_id == zone_id)
        .order_by(PolicyTrustEvent.id.desc())
        .limit(limit)
    )
    return list(session.scalars(q))


def add_trust_event(session: Session, event: PolicyTrustEvent) -> None:
    session.add(event)
    session.flush()
