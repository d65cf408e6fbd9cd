"""A zone's policy trust: the safety layer distrusts a policy the fallback keeps rescuing; an operator (or
a new spec revision) trusts it again, or it is retried on probation after a set time (the safety layer
writes those changes: service.actions.safety.distrust). The flag is a column of the zone row, so every process obeys it;
the registry (``policy_trust_events``) keeps who and why. See docs/service.md, "Safety layer"."""

from __future__ import annotations

from sqlalchemy.orm import Session

from service import audit
from service.db.models import PolicyTrustEvent, Zone, utcnow
from service.db.unit_of_work import after_commit
from service.errors import ConflictError
from service.policies.cache import PolicyCache
from service.specs import repository as specs_repo
from service.zones import repository as repo
from service.zones.missing import not_found
from service.zones.schemas import PolicyTrust, PolicyTrustOut, TrustEventOut


def event_view(e: PolicyTrustEvent) -> TrustEventOut:
    return TrustEventOut(
        event=e.event, actor=e.actor, reason=e.reason, fallback_share=e.fallback_share, at=e.created_at
    )


def trust_view(zone: Zone, last: PolicyTrustEvent | None) -> PolicyTrust:
    distrusted = zone.policy_distrusted_at is not None
    probation = not distrusted and zone.policy_probation_at is not None
    return PolicyTrust(
        state="distrusted" if distrusted else "probation" if probation else "trusted",
        since=zone.policy_distrusted_at if distrusted else zone.policy_probation_at if probation else None,
        fallback_share=zone.policy_distrust_share if distrusted else None,
        probation_at=zone.policy_probation_at if distrusted else None,
        probation_count=zone.policy_probation_count or 0,
        last_event=event_view(last) if last is not None else None,
    )


def zone_trust(session: Session, zone: Zone) -> PolicyTrust:
    return trust_view(zone, next(iter(repo.trust_events(session, zone.id, 1)), None))


def policy_trust(session: Session, zone_id: str) -> PolicyTrustOut:
    zone = repo.get(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    events = repo.trust_events(session, zone_id)
    view = trust_view(zone, events[0] if events else None)
    return PolicyTrustOut(**view.model_dump(), zone_id=zone_id, events=[event_view(e) for e in events])


def re_enable(session: Session, cache: PolicyCache, zone_id: str, reason: str, actor: str) -> PolicyTrustOut:
    """Operator: trust the zone's policy again (recorded with who and why; a probation ends, its count
    back to 0); 409 if it is neither distrusted nor on probation.
    Every process sees the new zone version within ``policy_cache_ttl_s`` and restarts its share."""
    zone = repo.lock(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    if zone.policy_distrusted_at is None and zone.policy_probation_at is None:
        raise ConflictError(
            f"the policy of zone {zone_id!r} is not distrusted; nothing to re-enable", "zone_id"
        )
    zone.policy_distrusted_at, zone.policy_distrust_share = None, None
    zone.policy_probation_at, zone.policy_probation_count = None, 0
    zone.version += 1
    zone.updated_at = utcnow()
    repo.add_trust_event(
        session,
        PolicyTrustEvent(
            zone_id=zone.id, event="re_enabled", actor=actor, reason=reason, created_at=utcnow()
        ),
    )
    rev = specs_repo.by_id(session, zone.active_spec_id)
    after_commit(session, lambda: cache.install(zone, rev, None))
    audit.after_commit(session, "trust.re_enabled", actor, reason, zone=zone_id)
    return policy_trust(session, zone_id)
