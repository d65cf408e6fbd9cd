"""Posting a spec: validate against the family, generate the policy, record the revision, activate it."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy.orm import Session

from service.db.models import SpecRevision, Zone, utcnow
from service.errors import InvalidInput, NotFound, OutsideEnvelope
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies.service import PolicyCache, policy_id_for
from service.policy_model import Artefact, GeneratedPolicy, SpecInputError
from service.specs import repository as repo
from service.zones import repository as zones_repo


def check_units(units: dict[str, str] | None, art: Artefact, sections: tuple[str, ...]) -> None:
    if not units:
        return
    known = {v["name"]: v["unit"] for sec in sections for v in art.manifest[sec]}
    for name, unit in units.items():
        if name not in known:
            raise InvalidInput(f"units: unknown name {name!r}; known names {sorted(known)}", f"units.{name}")
        if unit != known[name]:
            raise InvalidInput(
                f"units.{name}: {unit!r} is not the family's unit {known[name]!r}; send values in "
                f"{known[name]}",
                f"units.{name}",
            )


def revision_view(rev: SpecRevision, active_id: int | None) -> dict[str, Any]:
    return {
        "zone_id": rev.zone_id,
        "revision": rev.revision,
        "mu": rev.mu,
        "psi": rev.psi,
        "source": rev.source,
        "actor": rev.actor,
        "reason": rev.reason,
        "created_at": rev.created_at,
        "extrapolated": rev.extrapolated,
        "envelope_violations": rev.envelope_violations,
        "artefact_version": rev.artefact_version,
        "artefact_hash": rev.artefact_hash,
        "policy_id": rev.policy_id,
        "generation_ms": rev.generation_ms,
        "active": rev.id == active_id,
    }


def activate(
    session: Session,
    zone: Zone,
    art: Artefact,
    metrics: ServiceMetrics,
    *,
    mu: dict[str, float] | None,
    psi: dict[str, float] | None,
    source: str,
    actor: str,
    reason: str,
    allow_extrapolation: bool = False,
) -> tuple[SpecRevision, GeneratedPolicy]:
    """Validate, generate and record a revision and make it the zone's active one (no commit).

    ``zone`` must be locked (:func:`service.zones.repository.lock`). Omitted mu/psi keep the active ones.
    """
    current = repo.by_id(session, zone.active_revision_id)
    if mu is None or psi is None:
        if current is None:
            missing = "mu" if mu is None else "psi"
            raise InvalidInput(f"{missing} is required: zone {zone.id!r} has no active spec yet", missing)
        mu = dict(current.mu) if mu is None else mu
        psi = dict(current.psi) if psi is None else psi
    try:
        _, _, violations = art.check_spec(mu, psi)
    except SpecInputError as exc:
        raise InvalidInput(str(exc), exc.field) from None
    if violations and not allow_extrapolation:
        raise OutsideEnvelope(
            "; ".join(violations)
            + ". Set allow_extrapolation=true to accept it anyway (the revision is flagged).",
            violations[0].split("=", 1)[0],
        )
    t0 = time.perf_counter()
    generated = art.generate(mu, psi)
    gen_s = time.perf_counter() - t0
    metrics.generation_latency.labels(art.family).observe(gen_s)
    zone.revision_seq += 1
    rev = SpecRevision(
        zone_id=zone.id,
        revision=zone.revision_seq,
        mu=generated.mu,
        psi=generated.psi,
        source=source,
        actor=actor,
        reason=reason,
        created_at=utcnow(),
        extrapolated=bool(violations),
        envelope_violations=violations,
        artefact_version=art.artefact_version,
        artefact_hash=art.version_hash,
        policy_id=policy_id_for(art.version_hash, generated.mu, generated.psi),
        generation_ms=gen_s * 1e3,
    )
    repo.add(session, rev)
    zone.active_revision_id = rev.id
    zone.version += 1
    zone.updated_at = utcnow()
    zone.mu_pending_since = None
    session.flush()
    return rev, generated


def post_spec(
    session: Session,
    registry: ArtefactRegistry,
    cache: PolicyCache,
    metrics: ServiceMetrics,
    zone_id: str,
    body: Any,
    actor: str,
) -> dict[str, Any]:
    zone = zones_repo.lock(session, zone_id)
    if zone is None:
        raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
    art = registry.for_zone(zone.family)
    check_units(body.units, art, ("mu", "psi"))
    rev, generated = activate(
        session,
        zone,
        art,
        metrics,
        mu=body.mu,
        psi=body.psi,
        source="operator",
        actor=actor,
        reason=body.reason,
        allow_extrapolation=body.allow_extrapolation,
    )
    session.commit()
    committed(cache, metrics, zone, rev, generated, art.family)
    return revision_view(rev, zone.active_revision_id)


def committed(
    cache: PolicyCache,
    metrics: ServiceMetrics,
    zone: Zone,
    rev: SpecRevision,
    generated: GeneratedPolicy,
    family: str,
) -> None:
    """Bookkeeping once a revision is committed: serve it here at once, count it."""
    cache.install(zone, rev, generated)
    metrics.spec_revisions.labels(family, rev.source).inc()
    if rev.extrapolated:
        metrics.extrapolations.labels(family).inc()


def get_revision(session: Session, zone_id: str, revision: int) -> dict[str, Any]:
    zone = zones_repo.get(session, zone_id)
    if zone is None:
        raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
    rev = repo.get(session, zone_id, revision)
    if rev is None:
        raise NotFound(f"zone {zone_id!r} has no revision {revision}", "revision")
    return revision_view(rev, zone.active_revision_id)


def list_revisions(session: Session, zone_id: str, limit: int, before: int | None) -> dict[str, Any]:
    zone = zones_repo.get(session, zone_id)
    if zone is None:
        raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
    revs = repo.history(session, zone_id, limit, before)
    return {
        "revisions": [revision_view(r, zone.active_revision_id) for r in revs],
        "next_before": revs[-1].revision if len(revs) == limit and revs[-1].revision > 1 else None,
    }
