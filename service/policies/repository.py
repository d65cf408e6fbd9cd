"""SQL of the policies domain: policy rows, the cheap zone-version probe and the active-spec load."""

from __future__ import annotations

from sqlalchemy import Connection, select
from sqlalchemy.orm import Session

from service.db.models import Policy, SpecRevision, Zone

_zones = Zone.__table__


def get(session: Session, policy_id: str) -> Policy | None:
    return session.get(Policy, policy_id)


def add_if_absent(session: Session, policy: Policy) -> Policy:
    """Content-addressed: an identical policy generated before is reused."""
    existing = session.get(Policy, policy.id)
    if existing is not None:
        return existing
    session.add(policy)
    session.flush()
    return policy


def zone_version(conn: Connection, zone_id: str) -> int | None:
    """The zone's activation counter (one primary-key read), or None if the zone does not exist or is
    archived."""
    q = select(_zones.c.version).where(_zones.c.id == zone_id, _zones.c.archived_at.is_(None))
    return conn.execute(q).scalar()


def zone_versions(conn: Connection, zone_ids: list[str]) -> dict[str, int]:
    """Activation counters of these zones (one indexed read; absent or archived ids are missing from the
    result, so the cache drops them)."""
    out: dict[str, int] = {}
    for i in range(0, len(zone_ids), 500):
        rows = conn.execute(
            select(_zones.c.id, _zones.c.version).where(
                _zones.c.id.in_(zone_ids[i : i + 500]), _zones.c.archived_at.is_(None)
            )
        )
        out.update({zid: int(v) for zid, v in rows})
    return out


def zone_with_active(session: Session, zone_id: str) -> tuple[Zone, SpecRevision | None] | None:
    zone = session.get(Zone, zone_id, populate_existing=True)
    if zone is None or zone.archived_at is not None:
        return None
    rev = session.get(SpecRevision, zone.active_spec_id) if zone.active_spec_id else None
    return zone, rev


def all_zone_ids(session: Session) -> list[str]:
    return list(session.scalars(select(Zone.id).where(Zone.archived_at.is_(None)).order_by(Zone.id)))
