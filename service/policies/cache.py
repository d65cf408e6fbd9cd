"""The per-process cache of active zone policies (the actions fast path reads only this).

Each entry remembers the zone row's ``version`` (bumped on every activation). A lookup older than
``ttl`` seconds re-reads that one integer; when it changed — a spec posted to another process sharing
the database — the active revision is loaded and its policy regenerated (deterministic, ~0.1 ms). So
every process serves a new spec within ``ttl`` (default 0.5 s) without a query per request.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from policy_artefact import Artefact, GeneratedPolicy
from service.db.models import SpecRevision, Zone
from service.errors import NotFoundError, UnavailableError
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies import repository as repo

log = logging.getLogger("dcopilot.policies")


@dataclass(frozen=True)
class ActivePolicy:
    spec_id: int
    revision: int
    policy_id: str
    generated: GeneratedPolicy
    mu: dict[str, float]
    psi: dict[str, float]
    extrapolated: bool

    @classmethod
    def from_revision(cls, rev: SpecRevision, generated: GeneratedPolicy) -> ActivePolicy:
        return cls(
            spec_id=rev.id,
            revision=rev.revision,
            policy_id=rev.policy_id,
            generated=generated,
            mu=dict(rev.mu),
            psi=dict(rev.psi),
            extrapolated=bool(rev.extrapolated),
        )


@dataclass
class CachedZone:
    zone_id: str
    family: str
    artefact: Artefact | None
    version: int
    active: ActivePolicy | None
    checked_at: float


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
        """Load every zone's active policy (restart recovery); returns the number of zones."""
        with self._sessions() as s:
            ids = repo.all_zone_ids(s)
        for zid in ids:
            try:
                self._load(zid, "startup")
            except (UnavailableError, NotFoundError) as exc:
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
            raise NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
        if entry is not None and entry.version == version:
            entry.checked_at = now
            return entry
        return self._load(zone_id, "changed" if entry is not None else "miss")

    def _load(self, zone_id: str, reason: str) -> CachedZone:
        with self._sessions() as s:
            found = repo.zone_with_active(s, zone_id)
            if found is None:
                self._zones.pop(zone_id, None)
                raise NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
            entry = self.build(*found)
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

    def install(self, zone: Zone, rev: SpecRevision | None, generated: GeneratedPolicy | None) -> None:
        """After a commit in this process: serve the new state at once."""
        self._store(self.build(zone, rev, generated))
