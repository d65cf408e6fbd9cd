from __future__ import annotations

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, SpecRevision, Zone


def get(session: Session, zone_id: str) -> Zone | None:
    return session.get(Zone, zone_id)


def lock(session: Session, zone_id: str) -> Zone | None:
    """Take the zone's write lock for this transaction (row lock on PostgreSQL, the write lock on SQLite)
    and return the fresh row; serialises concurrent spec posts and telemetry for one zone."""
    res = session.execute(update(Zone).where(Zone.id == zone_id).values(revision_seq=Zone.revision_seq))
    if res.rowcount == 0:
        return None
    return session.get(Zone, zone_id, populate_existing=True)


def list_with_active(session: Session) -> list[tuple[Zone, SpecRevision | None]]:
    rows = session.execute(
        select(Zone, SpecRevision)
        .outerjoin(SpecRevision, SpecRevision.id == Zone.active_spec_id)
        .order_by(Zone.id)
    ).all()
    return [(z, r) for z, r in rows]


def latest_step(session: Session, zone_id: str) -> ActionStep | None:
    q = select(ActionStep).where(ActionStep.zone_id == zone_id).order_by(ActionStep.id.desc()).limit(1)
    return session.scalar(q)


def add(session: Session, zone: Zone) -> None:
    session.add(zone)
    session.flush()
