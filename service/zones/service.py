"""Zones: create or update (PUT), views with the active spec, SLA state and the mu estimate."""

from __future__ import annotations

import time
from typing import Literal

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from service import audit
from service.actions.inputs import time_zone
from service.actions.integration import Supervisory
from service.db.models import ActionStep, SpecRevision, Zone, ZoneEvent, utcnow
from service.db.unit_of_work import after_commit
from service.errors import ConflictError, InvalidInputError
from service.policies.cache import PolicyCache
from service.specs import repository as specs_repo
from service.specs import service as specs
from service.telemetry.schemas import MuVectorOut
from service.timestamps import to_datetime
from service.zones import repository as repo
from service.zones.missing import not_found
from service.zones.schemas import SlaState, ZoneArchived, ZoneList, ZoneOut, ZonePut
from service.zones.staleness import in_band
from service.zones.trust import zone_trust


def sla_view(step: ActionStep | None, stale_after_s: float, now: float | None = None) -> SlaState:
    """The zone's SLA state from its last step; stale once that step was received more than
    `stale_after_s` ago (server clock: a silent BMS never shows a frozen "in band")."""
    if step is None:
        return SlaState(state="unknown", stale_after_s=stale_after_s)
    t_v, h_v = step.temperature_violation, step.humidity_violation
    age = max(0.0, (time.time() if now is None else now) - step.received_at)
    state: Literal["ok", "violating", "stale"] = (
        "stale" if age > stale_after_s else "ok" if in_band(t_v, h_v) is not False else "violating"
    )
    return SlaState(
        state=state,
        temperature_violation=t_v,
        humidity_violation=h_v,
        mode=step.mode,
        last_step_at=to_datetime(step.t),
        last_step_received_at=to_datetime(step.received_at),
        last_step_age_s=age,
        stale_after_s=stale_after_s,
    )


def zone_view(
    session: Session, zone: Zone, active: SpecRevision | None, step: ActionStep | None, stale_after_s: float
) -> ZoneOut:
    return ZoneOut(
        id=zone.id,
        family=zone.family,
        title=zone.title,
        auto_mu=zone.auto_mu,
        time_zone=zone.time_zone,
        integration=zone.integration or "direct",
        created_at=zone.created_at,
        created_by=zone.created_by,
        updated_at=zone.updated_at,
        version=zone.version,
        active_spec=specs.revision_view(active, zone.active_spec_id) if active is not None else None,
        active_policy_id=active.policy_id if active is not None else None,
        sla=sla_view(step, stale_after_s),
        mu_estimate=zone.mu_estimate,
        mu_estimate_stderr=zone.mu_estimate_stderr,
        mu_estimate_status=zone.mu_estimate_status,
        mu_estimate_at=to_datetime(zone.mu_estimate_time),
        mu_pending_since=to_datetime(zone.mu_pending_since),
        mu_vector=MuVectorOut.of(zone.mu_vector) if zone.mu_vector else None,
        policy_trust=zone_trust(session, zone),
    )


class ZoneService:
    """Creating and updating zones (a PUT may carry a spec, activated through :class:`SpecService`)."""

    def __init__(self, spec_service: specs.SpecService, cache: PolicyCache, stale_after_s: float) -> None:
        self._specs, self._cache, self._stale_after_s = spec_service, cache, stale_after_s

    def put(self, session: Session, zone_id: str, body: ZonePut, actor: str) -> tuple[ZoneOut, bool]:
        """Create the zone or update its title/auto_mu (and optionally post a spec); returns
        (view, created)."""
        art = self._specs.registry.get(body.family)
        time_zone(body.time_zone)  # an unknown IANA name is refused before anything changes
        if body.integration == "supervisory" and art is not None:
            try:
                Supervisory.of(art)
            except ValueError as exc:
                raise InvalidInputError(
                    f"integration 'supervisory': {exc}; use 'direct'", "integration"
                ) from None
        archived = repo.get(session, zone_id, include_archived=True)
        if archived is not None and archived.archived_at is not None:
            raise ConflictError(
                f"zone {zone_id!r} was archived on {archived.archived_at:%Y-%m-%d %H:%M} UTC by "
                f"{archived.archived_by}; archived ids are not reused (its revisions stay in the registry), "
                "choose a new zone id",
                "zone_id",
            )
        zone = repo.lock(session, zone_id)
        created, rewired = zone is None, False
        now = utcnow()
        if zone is None:
            zone = Zone(
                id=zone_id,
                family=art.family,
                title=body.title,
                auto_mu=body.auto_mu,
                time_zone=body.time_zone,
                integration=body.integration,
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
            audit.after_commit(session, "zone.created", actor, "", zone=zone_id, family=art.family)
        else:
            if zone.family != art.family:
                raise ConflictError(
                    f"zone {zone_id!r} is bound to family {zone.family!r}; a zone cannot change family "
                    "(create a new zone instead)",
                    "family",
                )
            rewired = zone.time_zone != body.time_zone or zone.integration != body.integration
            if rewired:
                zone.version += 1  # other processes reload the zone (time of day, wiring) within the TTL
            zone.title, zone.auto_mu, zone.time_zone = body.title, body.auto_mu, body.time_zone
            zone.integration = body.integration
            zone.updated_at = now
        rev: SpecRevision | None
        if body.spec is not None:
            rev = self._specs.post_operator_spec(session, zone, body.spec, actor, where="spec.")
        else:
            rev = specs_repo.by_id(session, zone.active_spec_id)
            if created or rewired:  # this process serves the new wiring at once
                new_zone, new_rev = zone, rev
                after_commit(session, lambda: self._cache.install(new_zone, new_rev, None))
        view = zone_view(session, zone, rev, repo.latest_step(session, zone_id), self._stale_after_s)
        return view, created

    def archive(self, session: Session, zone_id: str, reason: str, actor: str) -> ZoneArchived:
        """Archive the zone: it stops serving, its telemetry aggregates and step records are deleted, and
        a `zone_events` row records who, when, why and how much was purged. Spec revisions are kept."""
        zone = repo.lock(session, zone_id)
        if zone is None:
            raise not_found(session, zone_id)
        now = utcnow()
        purged = repo.purge_telemetry(session, zone_id)
        zone.archived_at, zone.archived_by, zone.updated_at = now, actor, now
        zone.version += 1  # every process drops the zone within the cache TTL
        revisions = specs_repo.count(session, zone_id)
        repo.add_event(
            session,
            ZoneEvent(zone_id=zone_id, kind="archived", actor=actor, reason=reason, at=now,
                      detail={**purged, "revisions_kept": revisions, "family": zone.family}),
        )  # fmt: skip
        after_commit(session, lambda: self._cache.forget(zone_id))
        audit.after_commit(session, "zone.archived", actor, reason, zone=zone_id, purged=purged)
        return ZoneArchived(
            zone_id=zone_id,
            archived_at=now,
            archived_by=actor,
            reason=reason,
            purged=purged,
            revisions_kept=revisions,
        )


def live_zone(session: Session, zone_id: str) -> Zone:
    """The live (not archived) zone, else the 404 that says why."""
    zone = repo.get(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    return zone


def get_zone(session: Session, zone_id: str, stale_after_s: float) -> ZoneOut:
    zone = live_zone(session, zone_id)
    active = specs_repo.by_id(session, zone.active_spec_id)
    return zone_view(session, zone, active, repo.latest_step(session, zone_id), stale_after_s)


def list_zones(session: Session, stale_after_s: float) -> ZoneList:
    return ZoneList(
        zones=[
            zone_view(session, z, r, repo.latest_step(session, z.id), stale_after_s)
            for z, r in repo.list_with_active(session)
        ]
    )
