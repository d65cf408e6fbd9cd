"""Zones: create or update (PUT), views with the active spec, SLA state and the mu estimate."""

from __future__ import annotations

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from service.db.models import ActionStep, SpecRevision, Zone, utcnow
from service.db.unit_of_work import after_commit
from service.errors import ConflictError, NotFoundError
from service.policies.cache import PolicyCache
from service.specs import repository as specs_repo
from service.specs import service as specs
from service.timestamps import to_datetime
from service.zones import repository as repo
from service.zones.schemas import SlaState, ZoneList, ZoneOut, ZonePut


def sla_view(step: ActionStep | None) -> SlaState:
    if step is None:
        return SlaState(state="unknown")
    t_v, h_v = step.temperature_violation, step.humidity_violation
    violating = (t_v or 0.0) > 0 or (h_v or 0.0) > 0
    return SlaState(
        state="violating" if violating else "ok",
        temperature_violation=t_v,
        humidity_violation=h_v,
        mode=step.mode,
        last_step_at=to_datetime(step.t),
    )


def zone_view(zone: Zone, active: SpecRevision | None, step: ActionStep | None) -> ZoneOut:
    return ZoneOut(
        id=zone.id,
        family=zone.family,
        title=zone.title,
        auto_mu=zone.auto_mu,
        created_at=zone.created_at,
        created_by=zone.created_by,
        updated_at=zone.updated_at,
        version=zone.version,
        active_spec=specs.revision_view(active, zone.active_spec_id) if active is not None else None,
        active_policy_id=active.policy_id if active is not None else None,
        sla=sla_view(step),
        mu_estimate=zone.mu_estimate,
        mu_estimate_stderr=zone.mu_estimate_stderr,
        mu_estimate_status=zone.mu_estimate_status,
        mu_estimate_at=to_datetime(zone.mu_estimate_time),
        mu_pending_since=to_datetime(zone.mu_pending_since),
    )


class ZoneService:
    """Creating and updating zones (a PUT may carry a spec, activated through :class:`SpecService`)."""

    def __init__(self, spec_service: specs.SpecService, cache: PolicyCache) -> None:
        self._specs, self._cache = spec_service, cache

    def put(self, session: Session, zone_id: str, body: ZonePut, actor: str) -> tuple[ZoneOut, bool]:
        """Create the zone or update its title/auto_mu (and optionally post a spec); returns
        (view, created)."""
        art = self._specs.registry.get(body.family)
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
        if body.spec is not None:
            rev = self._specs.post_operator_spec(session, zone, body.spec, actor, where="spec.")
        else:
            rev = specs_repo.by_id(session, zone.active_spec_id)
            if created:
                new_zone = zone
                after_commit(session, lambda: self._cache.install(new_zone, None, None))
        return zone_view(zone, rev, repo.latest_step(session, zone_id)), created


def get_zone(session: Session, zone_id: str) -> ZoneOut:
    zone = repo.get(session, zone_id)
    if zone is None:
        raise NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
    return zone_view(zone, specs_repo.by_id(session, zone.active_spec_id), repo.latest_step(session, zone_id))


def list_zones(session: Session) -> ZoneList:
    return ZoneList(
        zones=[zone_view(z, r, repo.latest_step(session, z.id)) for z, r in repo.list_with_active(session)]
    )
