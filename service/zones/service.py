from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from service.db.models import SpecRevision, Zone, utcnow
from service.errors import Conflict, NotFound
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies.service import PolicyCache
from service.specs import repository as specs_repo
from service.specs import service as specs
from service.zones import repository as repo


def _ts(t: float | None) -> datetime | None:
    return datetime.fromtimestamp(t, UTC) if t is not None else None


def zone_view(zone: Zone, active: SpecRevision | None) -> dict[str, Any]:
    return {
        "id": zone.id,
        "family": zone.family,
        "title": zone.title,
        "auto_mu": zone.auto_mu,
        "created_at": zone.created_at,
        "created_by": zone.created_by,
        "version": zone.version,
        "active": specs.revision_view(active, zone.active_revision_id) if active is not None else None,
        "mu_estimate": zone.mu_estimate,
        "mu_pending_since": _ts(zone.mu_pending_since),
    }


def create_zone(
    session: Session,
    registry: ArtefactRegistry,
    cache: PolicyCache,
    metrics: ServiceMetrics,
    body: Any,
    actor: str,
) -> dict[str, Any]:
    art = registry.get(body.family)
    if repo.get(session, body.id) is not None:
        raise Conflict(f"zone {body.id!r} already exists", "id")
    now = utcnow()
    zone = Zone(
        id=body.id,
        family=art.family,
        title=body.title,
        auto_mu=body.auto_mu,
        created_at=now,
        created_by=actor,
        version=0,
        revision_seq=0,
        updated_at=now,
    )
    try:
        repo.add(session, zone)
    except IntegrityError:
        session.rollback()
        raise Conflict(f"zone {body.id!r} already exists", "id") from None
    rev = generated = None
    if body.spec is not None:
        specs.check_units(body.spec.units, art, ("mu", "psi"))
        rev, generated = specs.activate(
            session,
            zone,
            art,
            metrics,
            mu=body.spec.mu,
            psi=body.spec.psi,
            source="operator",
            actor=actor,
            reason=body.spec.reason,
            allow_extrapolation=body.spec.allow_extrapolation,
        )
    session.commit()
    if rev is not None and generated is not None:
        specs.committed(cache, metrics, zone, rev, generated, art.family)
    return zone_view(zone, rev)


def get_zone(session: Session, zone_id: str) -> dict[str, Any]:
    zone = repo.get(session, zone_id)
    if zone is None:
        raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
    return zone_view(zone, specs_repo.by_id(session, zone.active_revision_id))


def list_zones(session: Session) -> dict[str, Any]:
    return {"zones": [zone_view(z, r) for z, r in repo.list_with_active(session)]}
