"""The 404 of a zone that is not live, in one place: the zone routes, the action path's cache and
telemetry all say the same (it never existed, or when and by whom it was archived)."""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.errors import NotFoundError
from service.zones import repository as repo


def not_found(session: Session, zone_id: str) -> NotFoundError:
    """The 404 of a zone that is not live: it never existed, or it was archived (when, by whom)."""
    zone = repo.get(session, zone_id, include_archived=True)
    if zone is not None and zone.archived_at is not None:
        return NotFoundError(
            f"zone {zone_id!r} was archived on {zone.archived_at:%Y-%m-%d %H:%M} UTC by {zone.archived_by}; "
            "its telemetry was purged and its spec revisions stay in the registry",
            "zone_id",
        )
    return NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
