"""The per-process cache of active zone policies.

Each entry remembers the zone row's ``version`` (bumped on every activation). A lookup older than
``ttl`` seconds re-reads that one integer; when it changed — a spec posted to another process sharing
the database — the active revision is loaded and its policy regenerated (deterministic, ~0.1 ms). So
every process serves a new spec within ``ttl`` (default 0.5 s) without a per-request query.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import safetensors.numpy
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from service.db.models import SpecRevision, Zone
from service.errors import NotFound, Unavailable
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies import repository as repo
from service.policy_model import Artefact, GeneratedPolicy

log = logging.getLogger("dcopilot.policies")


def policy_id_for(artefact_hash: str, mu: dict[str, float], psi: dict[str, float]) -> str:
    """A stable id of the policy generated from (artefact, mu, psi) — independent of float noise."""
    payload = json.dumps({"a": artefact_hash, "mu": mu, "psi": psi}, sort_keys=True).encode()
    return hashlib.sha256(payload).hexdigest()[:16]


@dataclass(frozen=True)
class ActivePolicy:
    revision_id: int
    revision: int
    policy_id: str
    generated: GeneratedPolicy
    mu: dict[str, float]
    psi: dict[str, float]
    extrapolated: bool
    artefact_hash: str  # of the artefact the revision was made with

    @classmethod
    def from_revision(cls, rev: SpecRevision, generated: GeneratedPolicy) -> ActivePolicy:
        return cls(
            revision_id=rev.id,
            revision=rev.revision,
            policy_id=rev.policy_id,
            generated=generated,
            mu=dict(rev.mu),
            psi=dict(rev.psi),
            extrapolated=bool(rev.extrapolated),
            artefact_hash=rev.artefact_hash,
        )


@dataclass
class CachedZone:
    zone_id: str
    family: str
    artefact: Artefact | None
    version: int
    active: ActivePolicy | None
    checked_at: float

    @property
    def artefact_current(self) -> bool | None:
        if self.active is None or self.artefact is None:
            return None
        return self.active.artefact_hash == self.artefact.version_hash


class PolicyCache:
    def __init__(
        self,
        engine: Engine,
        sessions: sessionmaker[Session],
        registry: ArtefactRegistry,
        metrics: ServiceMetrics,
        ttl: float,
    ) -> None:
        self._engine, self._sessions, self._registry = engine, sessions, registry
        self._metrics, self._ttl = metrics, ttl
        self._zones: dict[str, CachedZone] = {}
        self._lock = threading.Lock()

    def warm(self) -> int:
        """Load every zone's active policy (start-up restore); returns the number of zones."""
        with self._sessions() as s:
            ids = repo.all_zone_ids(s)
        for zid in ids:
            try:
                self._load(zid, "startup")
            except Unavailable as exc:
                log.error("zone %s not restored: %s", zid, exc.message)
        return len(ids)

    def get(self, zone_id: str) -> CachedZone:
        entry = self._zones.get(zone_id)
        now = time.monotonic()
        if entry is not None and now - entry.checked_at < self._ttl:
            return entry
        with self._engine.connect() as conn:
            version = repo.zone_version(conn, zone_id)
        if version is None:
            self._zones.pop(zone_id, None)
            raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
        if entry is not None and entry.version == version:
            entry.checked_at = now
            return entry
        return self._load(zone_id, "changed" if entry is not None else "miss")

    def _load(self, zone_id: str, reason: str) -> CachedZone:
        with self._sessions() as s:
            found = repo.zone_with_active(s, zone_id)
            if found is None:
                self._zones.pop(zone_id, None)
                raise NotFound(f"zone {zone_id!r} does not exist", "zone_id")
            zone, rev = found
            entry = self.build(zone, rev)
        self._metrics.policy_reloads.labels(reason).inc()
        return self._store(entry)

    def build(
        self, zone: Zone, rev: SpecRevision | None, generated: GeneratedPolicy | None = None
    ) -> CachedZone:
        art = self._registry.artefacts.get(zone.family)
        active = None
        if rev is not None and art is not None:
            if generated is None:
                generated = art.generate(rev.mu, rev.psi)
            active = ActivePolicy.from_revision(rev, generated)
        return CachedZone(zone.id, zone.family, art, zone.version, active, time.monotonic())

    def _store(self, entry: CachedZone) -> CachedZone:
        with self._lock:
            old = self._zones.get(entry.zone_id)
            if old is None or old.version <= entry.version:
                self._zones[entry.zone_id] = entry
                return entry
            return old

    def install(self, zone: Zone, rev: SpecRevision, generated: GeneratedPolicy) -> CachedZone:
        """After a commit in this process: serve the new policy at once."""
        return self._store(self.build(zone, rev, generated))

    def forget(self, zone_id: str) -> None:
        self._zones.pop(zone_id, None)


def policy_view(entry: CachedZone) -> dict[str, Any]:
    if entry.active is None or entry.artefact is None:
        raise NotFound(f"zone {entry.zone_id!r} has no active policy; post a spec first", "zone_id")
    art, a = entry.artefact, entry.active
    return {
        "zone_id": entry.zone_id,
        "family": entry.family,
        "policy_id": a.policy_id,
        "revision": a.revision,
        "mu": a.mu,
        "psi": a.psi,
        "extrapolated": a.extrapolated,
        "artefact_version": art.artefact_version,
        "artefact_hash": art.version_hash,
        "artefact_current": entry.artefact_current,
        "main_policy": {**art.spec.to_manifest(), "n_params": art.spec.n_params},
        "observations": art.obs_names,
        "actions": art.action_names,
        "normalisation": art.manifest["normalisation"],
        "weights_url": f"/v1/zones/{entry.zone_id}/policy/weights",
    }


def export_weights(entry: CachedZone) -> bytes:
    """The active main policy as safetensors (one tensor per layer) with everything needed to run it at
    the edge in the metadata: layout, observation/action names and bounds, normalisation."""
    view = policy_view(entry)
    a, art = entry.active, entry.artefact
    assert a is not None and art is not None
    tensors = {
        name: np.ascontiguousarray(a.generated.theta[s:e].reshape(shape))
        for name, s, e, shape in art.spec.param_slices()
    }
    meta = {
        "format": "dcopilot-main-policy-v1",
        "policy": json.dumps(
            {
                **{k: view[k] for k in ("zone_id", "family", "policy_id", "revision", "mu", "psi")},
                **{k: view[k] for k in ("artefact_version", "artefact_hash", "main_policy", "normalisation")},
                "observations": art.manifest["observations"],
                "actions": art.manifest["actions"],
                "action_mapping": "a = clip(mean, -1, 1); physical = low + (a + 1) / 2 * (high - low)",
            }
        ),
    }
    return safetensors.numpy.save(tensors, metadata=meta)
