"""Operator steps around a spec post: preview a draft (nothing written); the rollback is
:mod:`service.specs.rollback`."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np
from sqlalchemy.orm import Session

from policy_artefact import Artefact
from service.db.models import ActionStep, SpecRevision
from service.families.service import ArtefactRegistry
from service.specs import repository as repo
from service.specs import service as specs
from service.specs.schemas import (
    PolicyOutputPreview,
    SpecChange,
    SpecDraft,
    SpecPreview,
)
from service.zones import repository as zones_repo
from service.zones.missing import not_found


def changes(
    art: Artefact, active: dict[str, dict[str, float]] | None, proposed: dict[str, dict[str, float]]
) -> list[SpecChange]:
    out = []
    for section, variables in (("mu", art.manifest.mu), ("psi", art.manifest.psi)):
        units = {v.name: v.unit for v in variables}
        for name, value in proposed[section].items():
            before = active[section].get(name) if active is not None else None
            if before is None or abs(float(before) - value) > 1e-9:
                out.append(
                    SpecChange(
                        section=section,
                        name=name,
                        unit=units.get(name, ""),
                        active=before,
                        proposed=value,
                    )
                )
    return out


def preview(session: Session, registry: ArtefactRegistry, zone_id: str, body: SpecDraft) -> SpecPreview:
    """Validate a draft as a post would, and say what it would change; reads only."""
    zone = zones_repo.get(session, zone_id)
    if zone is None:
        raise not_found(session, zone_id)
    art = registry.for_zone(zone.family)
    mu_in, psi_in = specs.check_draft(zone, art, body)
    current = repo.by_id(session, zone.active_spec_id)
    mu, psi, violations = specs.validate(zone, art, current, mu_in, psi_in)
    accepted = not violations or body.allow_extrapolation
    active = {"mu": dict(current.mu), "psi": dict(current.psi)} if current is not None else None
    return SpecPreview(
        zone_id=zone.id,
        family=zone.family,
        active_revision=current.revision if current is not None else None,
        mu=mu,
        mu_source=specs.mu_source(zone, art, current, mu_in),
        psi=psi,
        inside_envelope=not violations,
        envelope_violations=violations,
        accepted=accepted,
        refusal=None if accepted else specs.refusal(violations),
        changes=changes(art, active, {"mu": mu, "psi": psi}),
        policy_output=policy_output(art, zones_repo.latest_step(session, zone.id), current, mu, psi),
    )


def policy_output(
    art: Artefact,
    step: ActionStep | None,
    current: SpecRevision | None,
    mu: dict[str, float],
    psi: dict[str, float],
) -> PolicyOutputPreview | None:
    """Both policies on the last recorded observation (every reading present and in its plausible range,
    else None: a guessed reading would make the comparison meaningless)."""
    if step is None:
        return None
    vec = np.empty(len(art.obs_names))
    for i, name in enumerate(art.obs_names):
        x = step.observation.get(name)
        if x is None or not math.isfinite(x) or not art.obs_low[i] <= x <= art.obs_high[i]:
            return None
        vec[i] = float(x)

    def setpoints(m: dict[str, float], p: dict[str, float]) -> dict[str, float]:
        out = np.clip(art.generate(m, p).action(vec), art.act_low, art.act_high)
        return dict(zip(art.action_names, out.tolist(), strict=True))

    return PolicyOutputPreview(
        t=step.t,
        time=datetime.fromtimestamp(step.t, UTC),
        active=setpoints(dict(current.mu), dict(current.psi)) if current is not None else None,
        proposed=setpoints(mu, psi),
    )
