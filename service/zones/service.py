"""Zones: create or update (PUT), views with the active spec, SLA state and the mu estimate."""

from __future__ import annotations

from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from service.db.models import ActionStep, SpecRevision, Zone, utcnow
from service.db.unit_of_work import after_commit
from service.errors import ConflictError, InvalidInputError, NotFoundError
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache
from service.specs import repository as specs_repo
from service.specs import service as specs
from service.timestamps import to_datetime
from service.zones import repository as repo


def sla_view(step: ActionStep | None) -> dict[str, Any]:
    if step is None:
        return {"state": "unknown"}
    t_v, h_v = step.temperature_violation, step.humidity_violation
    violating = (t_v or 0.0) > 0 or (h_v or 0.0) > 0
    return {
        "state": "violating" if violating else "ok",
        "temperature_violation": t_v,
        "humidity_violation": h_v,
        "mode": step.mode,
        "last_step_at": to_datetime(step.t),
    }


def zone_view(zone: Zone, active: SpecRevision | None, step: ActionStep | None) -> dict[str, Any]:
    return {
        "id": zone.id,
        "family": zone.family,
        "title": zone.title,
        "auto_mu": zone.auto_mu,
        "created_at": zone.created_at,
        "created_by": zone.created_by,
        "updated_at": zone.updated_at,
        "version": zone.version,
        "active_spec": specs.revision_view(active, zone.active_spec_id) if active is not None else None,
        "active_policy_id": active.policy_id if active is not None else None,
        "sla": sla_view(step),
        "mu_estimate": zone.mu_estimate,
        "mu_estimate_stderr": zone.mu_estimate_stderr,
        "mu_estimate_status": zone.mu_estimate_status,
        "mu_estimate_at": to_datetime(zone.mu_estimate_time),
        "mu_pending_since": to_datetime(zone.mu_pending_since),
    }


def put_zone(
    session: Session,
    registry: ArtefactRegistry,
    cache: PolicyCache,
    metrics: ServiceMetrics,
    zone_id: str,
    body: Any,
    actor: str,
) -> tuple[dict[str, Any], bool]:
    """Create the zone or update its title/auto_mu (and optionally post a spec); returns (view, created)."""
    art = registry.get(body.family)
    zone = repo.lock(session, zone_id)
    created = zone is None
    now = utcnow()
    if zone is None:
        zone = Zone(
            id=zone_id,
            family=art.family,
            title=body.title,
            auto_mu=body.auto_mu,
            created_at=now,
            created_by=actor,
            updated_at=now,
            version=0,
            revision_seq=0,
        )
        try:
            repo.add(session, zone)
        except IntegrityError:
            raise ConflictError(
                f"zone {zone_id!r} was created concurrently; retry the PUT", "zone_id"
            ) from None
    else:
        if zone.family != art.family:
            raise ConflictError(
                f"zone {zone_id!r} is bound to family {zone.family!r}; a zone cannot change family "
                "(create a new zone instead)",
                "family",
            )
        zone.title, zone.auto_mu, zone.updated_at = body.title, body.auto_mu, now
    rev = generated = None
    if body.spec is not None:
        if body.spec.family is not None and body.spec.family != zone.family:
            raise InvalidInputError(
                f"spec.family {body.spec.family!r} is not the zone's family {zone.family!r}", "spec.family"
            )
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
    else:
        rev = specs_repo.by_id(session, zone.active_spec_id)
    if generated is not None and rev is not None:
        specs.on_commit(session, cache, metrics, zone, rev, generated)
    elif created:
        after_commit(session, lambda: cache.install(zone, None, None))
    return zone_view(zone, rev, repo.latest_step(session, zone_id)), created


def get_zone(session: Session, zone_id: str) -> dict[str, Any]:
    zone = repo.get(session, zone_id)
    if zone is None:
        raise NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
    return zone_view(zone, specs_repo.by_id(session, zone.active_spec_id), repo.latest_step(session, zone_id))


def list_zones(session: Session) -> dict[str, Any]:
    return {
        "zones": [zone_view(z, r, repo.latest_step(session, z.id)) for z, r in repo.list_with_active(session)]
    }
