"""Rolling back to an earlier revision: its preview (nothing written) and the rollback itself, recorded as a
new revision with its own actor and reason.

A rollback whose spec is already the active one (a repeat, or a rollback to the active revision) is 409.
The check runs under the zone's write lock (:func:`service.zones.repository.lock`: a row lock on
PostgreSQL, the database write lock on SQLite), so concurrent rollbacks, from any number of processes,
make one revision: the others find it active and get the 409.
"""

from __future__ import annotations

from collections.abc import Mapping

from sqlalchemy.orm import Session

from service.db.models import SpecRevision, Zone
from service.errors import ConflictError, NotFoundError, OutsideEnvelopeError
from service.families.service import ArtefactRegistry
from service.specs import repository as repo
from service.specs import service as specs
from service.specs.revisions import changes, policy_output
from service.specs.schemas import (
    MuEstimateComparison,
    RollbackCreate,
    RollbackDraft,
    RollbackPreview,
    SpecOut,
)
from service.zones import repository as zones_repo
from service.zones.missing import not_found


def _same(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return a.keys() == b.keys() and all(abs(float(a[k]) - float(b[k])) <= 1e-9 for k in a)


def _already_active(zone: Zone, target: SpecRevision, current: SpecRevision | None) -> str | None:
    """The 409 message when the active revision already has ``target``'s spec, else None."""
    if current is None:
        return None
    if current.id == target.id:
        return f"revision {target.revision} is already the active revision of zone {zone.id!r}"
    if _same(current.mu, target.mu) and _same(current.psi, target.psi):
        return (
            f"revision {target.revision}'s spec is already active in zone {zone.id!r} (revision "
            f"{current.revision}, by {current.actor}); nothing to roll back"
        )
    return None


def _target(session: Session, zone_id: str, revision: int) -> SpecRevision:
    target = repo.by_revision(session, zone_id, revision)
    if target is None:
        raise NotFoundError(f"zone {zone_id!r} has no revision {revision}", "revision")
    return target


def _mu_estimate(zone: Zone, mu: Mapping[str, float]) -> MuEstimateComparison | None:
    name = specs.ESTIMATED_MU
    if zone.mu_estimate is None or name not in mu:
        return None
    return MuEstimateComparison(
        name=name,
        estimate=float(zone.mu_estimate),
        stderr=zone.mu_estimate_stderr,
        status=zone.mu_estimate_status,
        rollback=float(mu[name]),
        difference=float(mu[name]) - float(zone.mu_estimate),
    )


def preview(
    session: Session, registry: ArtefactRegistry, zone_id: str, revision: int, body: RollbackDraft
) -> RollbackPreview:
    """What a rollback to ``revision`` would activate, against the active revision and the mu estimate."""
    zone = zones_repo.get(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    target = _target(session, zone_id, revision)
    art = registry.for_zone(zone.family)
    current = repo.by_id(session, zone.active_spec_id)
    mu, psi, violations = specs.validate(zone, art, current, dict(target.mu), dict(target.psi))
    conflict = _already_active(zone, target, current)
    allowed = not violations or body.allow_extrapolation or target.extrapolated
    refusal = conflict or (None if allowed else specs.refusal(violations))
    active = {"mu": dict(current.mu), "psi": dict(current.psi)} if current is not None else None
    return RollbackPreview(
        zone_id=zone.id,
        family=zone.family,
        revision=target.revision,
        active_revision=current.revision if current is not None else None,
        mu=mu,
        psi=psi,
        already_active=conflict is not None,
        inside_envelope=not violations,
        envelope_violations=violations,
        accepted=refusal is None,
        refusal=refusal,
        changes=changes(art, active, {"mu": mu, "psi": psi}),
        mu_estimate=_mu_estimate(zone, mu),
        policy_output=policy_output(art, zones_repo.latest_step(session, zone.id), current, mu, psi),
    )


def rollback(
    session: Session,
    spec_service: specs.SpecService,
    zone_id: str,
    revision: int,
    body: RollbackCreate,
    actor: str,
) -> SpecOut:
    """Re-activate revision ``revision``'s (mu, psi) as a new revision that records the rollback."""
    zone = zones_repo.lock(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    target = _target(session, zone_id, revision)
    conflict = _already_active(zone, target, repo.by_id(session, zone.active_spec_id))
    if conflict is not None:
        raise ConflictError(conflict, "revision")
    art = spec_service.registry.for_zone(zone.family)
    change = specs.Activation(
        mu=dict(target.mu),
        psi=dict(target.psi),
        source="operator",
        actor=actor,
        reason=body.reason,
        allow_extrapolation=body.allow_extrapolation or target.extrapolated,
        rollback_of=target.revision,
    )
    try:
        rev = spec_service.activate(session, zone, art, change)
    except OutsideEnvelopeError as exc:
        raise OutsideEnvelopeError(
            f"revision {revision} is outside the current artefact's envelope: {exc.message}", exc.field
        ) from None
    return specs.revision_view(rev, zone.active_spec_id)
