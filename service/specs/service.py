"""Posting a spec: validate against the family, generate the policy, record the revision, activate it."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

from sqlalchemy.orm import Session

from policy_artefact import Artefact, GeneratedPolicy, SpecInputError
from service import audit
from service.db.models import PolicyTrustEvent, SpecRevision, Zone, utcnow
from service.db.unit_of_work import after_commit
from service.errors import InvalidInputError, NotFoundError, OutsideEnvelopeError
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache
from service.policies.service import record_policy
from service.specs import repository as repo
from service.specs.limits import check_hard_limits
from service.specs.schemas import SpecCreate, SpecDraft, SpecList, SpecOut
from service.units import convert
from service.zones import repository as zones_repo
from service.zones.missing import not_found

ESTIMATED_MU = "server_units"


def in_family_units(
    art: Artefact, units: dict[str, str] | None, mu: dict | None, psi: dict | None
) -> tuple[dict | None, dict | None]:
    """mu and psi converted into the family's units where `units` declares another (`F`, `degC`, ...)."""
    if not units:
        return mu, psi
    known = {v.name: v.unit for v in (*art.manifest.mu, *art.manifest.psi)}
    converted = convert({**(mu or {}), **(psi or {})}, units, known, "spec")
    return (
        None if mu is None else {k: converted[k] for k in mu},
        None if psi is None else {k: converted[k] for k in psi},
    )


def revision_view(rev: SpecRevision, active_id: int | None) -> SpecOut:
    return SpecOut(
        spec_id=rev.id,
        zone_id=rev.zone_id,
        revision=rev.revision,
        family=rev.family,
        mu=rev.mu,
        psi=rev.psi,
        source=rev.source,
        actor=rev.actor,
        reason=rev.reason,
        created_at=rev.created_at,
        inside_envelope=not rev.extrapolated,
        extrapolated=rev.extrapolated,
        envelope_violations=rev.envelope_violations,
        policy_id=rev.policy_id,
        generation_us=rev.generation_us,
        rollback_of=rev.rollback_of,
        active=rev.id == active_id,
    )


def mu_source(zone: Zone, art: Artefact, current: SpecRevision | None, mu: dict | None) -> str:
    """Where an omitted mu comes from: the request, the zone's telemetry estimate or the active spec."""
    if mu is not None:
        return "request"
    if zone.mu_estimate is not None and art.mu_names == [ESTIMATED_MU]:
        return "telemetry_estimate"
    return "active_spec" if current is not None else "request"


def _resolve(
    zone: Zone, art: Artefact, current: SpecRevision | None, mu: dict | None, psi: dict | None
) -> tuple[dict[str, float], dict[str, float]]:
    source = mu_source(zone, art, current, mu)
    if mu is None:
        if source == "telemetry_estimate":
            est = float(zone.mu_estimate or 0.0)
            if zone.mu_estimate_status == "outside_envelope":  # flagged: only the envelope edge is used
                est = min(max(est, float(art.mu_low[0])), float(art.mu_high[0]))
            mu = {ESTIMATED_MU: round(est, 2)}
        elif current is not None:
            mu = dict(current.mu)
        else:
            raise InvalidInputError(
                f"mu is required: zone {zone.id!r} has no telemetry estimate and no active spec yet; "
                f"send mu with {art.mu_names}",
                "mu",
            )
    if psi is None:
        if current is None:
            raise InvalidInputError(
                f"psi is required: zone {zone.id!r} has no active spec yet; send psi with {art.psi_names}",
                "psi",
            )
        psi = dict(current.psi)
    return mu, psi


def validate(
    zone: Zone, art: Artefact, current: SpecRevision | None, mu: dict | None, psi: dict | None
) -> tuple[dict[str, float], dict[str, float], list[str]]:
    """Resolve omitted mu/psi and check names, numbers and the envelope: (mu, psi, violations)."""
    mu, psi = _resolve(zone, art, current, mu, psi)
    try:
        mu_v, psi_v, violations = art.check_spec(mu, psi)
    except SpecInputError as exc:
        raise InvalidInputError(str(exc), exc.field) from None
    check_hard_limits(art.manifest, mu, psi)  # whatever allow_extrapolation will say
    mu = dict(zip(art.mu_names, mu_v.tolist(), strict=True))
    psi = dict(zip(art.psi_names, psi_v.tolist(), strict=True))
    return mu, psi, violations


def refusal(violations: list[str]) -> str:
    """The outside_envelope message of a refused spec."""
    return (
        "; ".join(violations) + ". Set allow_extrapolation=true to accept it anyway (the revision is "
        "flagged)."
    )


def check_draft(
    zone: Zone, art: Artefact, draft: SpecDraft, where: str = ""
) -> tuple[dict[str, float] | None, dict[str, float] | None]:
    """The checks of a drafted spec before its values: the optional family guard and declared units;
    returns (mu, psi) in the family's units. ``where`` prefixes the field names (``"spec."`` when the spec
    is nested in a zone PUT)."""
    if draft.family is not None and draft.family != zone.family:
        raise InvalidInputError(
            f"{where}family: this spec is for family {draft.family!r} but zone {zone.id!r} is bound to "
            f"family {zone.family!r}",
            f"{where}family",
        )
    return in_family_units(art, draft.units, draft.mu, draft.psi)


@dataclass(frozen=True)
class Activation:
    """A revision to record and activate: the (possibly partial) spec and who/why."""

    mu: dict[str, float] | None
    psi: dict[str, float] | None
    source: Literal["operator", "telemetry"]
    actor: str
    reason: str
    allow_extrapolation: bool = False
    rollback_of: int | None = None


class SpecService:
    """Spec revisions: validate against the family, generate the policy, record and activate it."""

    def __init__(self, registry: ArtefactRegistry, cache: PolicyCache, metrics: ServiceMetrics) -> None:
        self.registry, self._cache, self._metrics = registry, cache, metrics

    def activate(self, session: Session, zone: Zone, art: Artefact, change: Activation) -> SpecRevision:
        """Validate, generate and record a revision and make it the zone's active one; once the request
        commits it is served in this process at once. ``zone`` must be locked
        (:func:`service.zones.repository.lock`)."""
        current = repo.by_id(session, zone.active_spec_id)
        mu, psi, violations = validate(zone, art, current, change.mu, change.psi)
        if violations and not change.allow_extrapolation:
            raise OutsideEnvelopeError(refusal(violations), violations[0].split("=", 1)[0])
        t0 = time.perf_counter()
        generated = art.generate(mu, psi)
        gen_s = time.perf_counter() - t0
        self._metrics.generation_latency.labels(art.family).observe(gen_s)
        policy = record_policy(session, art, generated, gen_s * 1e6)
        zone.revision_seq += 1
        rev = SpecRevision(
            zone_id=zone.id,
            revision=zone.revision_seq,
            family=art.family,
            mu=generated.mu,
            psi=generated.psi,
            source=change.source,
            actor=change.actor,
            reason=change.reason,
            created_at=utcnow(),
            extrapolated=bool(violations),
            envelope_violations=violations,
            policy_id=policy.id,
            generation_us=gen_s * 1e6,
            rollback_of=change.rollback_of,
        )
        repo.add(session, rev)
        zone.active_spec_id = rev.id
        zone.version += 1
        zone.updated_at = utcnow()
        zone.mu_pending_since = zone.mu_pending_arrival = None
        if zone.policy_distrusted_at is not None or zone.policy_probation_at is not None:
            # a new revision is a new policy: trust starts afresh (distrust, probation and its count)
            zone.policy_distrusted_at, zone.policy_distrust_share = None, None
            zone.policy_probation_at, zone.policy_probation_count = None, 0
            why = f"spec revision {rev.revision} activated" + (f" ({change.reason})" if change.reason else "")
            session.add(
                PolicyTrustEvent(
                    zone_id=zone.id,
                    event="cleared_by_spec",
                    actor=change.actor,
                    reason=why,
                    created_at=utcnow(),
                )
            )
            audit.after_commit(session, "trust.cleared_by_spec", change.actor, why, zone=zone.id)
        session.flush()
        after_commit(session, lambda: self._serve_and_count(zone, rev, generated))
        _audit(session, rev, zone.family)
        return rev

    def _serve_and_count(self, zone: Zone, rev: SpecRevision, generated: GeneratedPolicy) -> None:
        self._cache.install(zone, rev, generated)
        self._metrics.spec_revisions.labels(rev.family, rev.source).inc()
        if rev.extrapolated:
            self._metrics.extrapolations.labels(rev.family).inc()

    def post_operator_spec(
        self, session: Session, zone: Zone, spec: SpecCreate, actor: str, where: str = ""
    ) -> SpecRevision:
        """An operator's spec for a locked zone (a spec post, or the spec inside a zone PUT)."""
        art = self.registry.for_zone(zone.family)
        mu, psi = check_draft(zone, art, spec, where)
        change = Activation(
            mu, psi, "operator", actor, spec.reason, allow_extrapolation=spec.allow_extrapolation
        )
        return self.activate(session, zone, art, change)

    def post(self, session: Session, zone_id: str, body: SpecCreate, actor: str) -> SpecOut:
        zone = zones_repo.lock(session, zone_id)
        if zone is None:
            raise not_found(session, zone_id)
        rev = self.post_operator_spec(session, zone, body, actor)
        return revision_view(rev, zone.active_spec_id)


def _audit(session: Session, rev: SpecRevision, family: str) -> None:
    """The audit line of an activated revision: posted, rolled back or regenerated from telemetry."""
    event = (
        "spec.rollback"
        if rev.rollback_of is not None
        else "spec.regenerated"
        if rev.source == "telemetry"
        else "spec.posted"
    )
    audit.after_commit(
        session, event, rev.actor, rev.reason, zone=rev.zone_id, revision=rev.revision, family=family,
        rollback_of=rev.rollback_of, mu=rev.mu, psi=rev.psi, extrapolated=rev.extrapolated,
        policy=rev.policy_id,
    )  # fmt: skip


def get_spec(session: Session, spec_id: int) -> SpecOut:
    rev = repo.by_id(session, spec_id)
    if rev is None:
        raise NotFoundError(f"spec {spec_id} does not exist", "spec_id")
    zone = zones_repo.get(session, rev.zone_id)
    return revision_view(rev, zone.active_spec_id if zone is not None else None)


def list_specs(session: Session, zone_id: str, limit: int, before: int | None) -> SpecList:
    zone = zones_repo.get(session, zone_id, include_archived=True)  # the registry outlives the zone
    if zone is None:
        raise not_found(session, zone_id)
    revs = repo.history(session, zone_id, limit, before)
    more = len(revs) == limit and revs[-1].revision > 1
    return SpecList(
        specs=[revision_view(r, zone.active_spec_id) for r in revs],
        next_before=revs[-1].revision if more else None,
    )
