"""SQL for the policy cache: a cheap version probe and the full active-spec load."""

from __future__ import annotations

from sqlalchemy import Connection, select
from sqlalchemy.orm import Session

from service.db.models import SpecRevision, Zone

_zones = Zone.__table__


def zone_version(conn: Connection, zone_id: str) -> int | None:
    """The zone's activation counter (one indexed primary-key read), or None if the zone does not exist."""
    return conn.execute(select(_zones.c.version).where(_zones.c.id == zone_id)).scalar()


def zone_with_active(session: Session, zone_id: str) -> tuple[Zone, SpecRevision | None] | None:
    zone = session.get(Zone, zone_id, populate_existing=True)
    if zone is None:
        return None
    rev = session.get(SpecRevision, zone.active_revision_id) if zone.active_revision_id else None
    return zone, rev


def all_zone_ids(session: Session) -> list[str]:
    return list(session.scalars(select(Zone.id).order_by(Zone.id)))
