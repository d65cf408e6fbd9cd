"""The per-process cache of active zone policies (the actions fast path reads only this).

Each entry remembers the zone row's ``version`` (bumped on every activation). A background job (run by
:class:`service.db.monitor.DatabaseMonitor` every ``policy_cache_ttl_s``) reads the versions of every
cached zone in one query; when one changed — a spec posted to another process sharing the database —
the active revision is loaded and its policy regenerated (deterministic, ~0.1 ms). So every process
serves a new spec within ~``ttl`` (default 0.5 s), and a control step never waits for the database: while
it is unreachable the check is skipped (``dcopilot_policy_version_checks_total{result="skipped"}`` counts
the steps served without a fresh check) and the last known policy keeps serving. Only a zone this
process has never seen needs the database (:meth:`PolicyCache.load`, off the event loop).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from sqlalchemy import Connection, Engine
from sqlalchemy.orm import Session, sessionmaker

from policy_artefact import Artefact, GeneratedPolicy
from service.db.models import SpecRevision, Zone
from service.errors import NotFoundError, UnavailableError
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.policies import repository as repo
from service.policies.plant_context import ContextValue, resolve
from service.zones.missing import not_found

log = logging.getLogger("dcopilot.policies")


class ZoneNotCachedError(Exception):
    """Internal: the zone must be loaded from the database (off the event loop) first."""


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
    time_zone: str = "UTC"  # the zone's IANA time zone (time-of-day observations)
    policy_distrusted: bool = False  # the zone row's trust flag (service.actions.safety)
    # the plant-context inputs of the artefact, resolved for this zone (service.policies.plant_context)
    plant_context: dict[str, ContextValue] = field(default_factory=dict)
    policy_probation_at: float | None = None  # the row's probation time (epoch s), see the safety layer
    policy_probation_count: int = 0  # the row's failed probations
    integration: str = "direct"  # direct | supervisory: which setpoints are written (actions.integration)
    # their values, computed once per entry (the action path reads them every step; read-only)
    context_values: dict[str, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.context_values = {k: v.value for k, v in self.plant_context.items()}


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
        # a step served from an entry not checked for this long was served without a fresh version check
        self._overdue = 2.0 * ttl + 1.0
        self._zones: dict[str, CachedZone] = {}
        self.db_ok: Callable[[], bool] = lambda: True  # set to the database monitor's view by the app
        # called with the zone id when a zone is archived (here, or seen gone by the version check)
        self.on_archive: list[Callable[[str], None]] = []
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
        """The cached zone (memory only); :class:`ZoneNotCachedError` when this process has not loaded it."""
        entry = self._zones.get(zone_id)
        if entry is None:
            raise ZoneNotCachedError(zone_id)
        if time.monotonic() - entry.checked_at > self._overdue:
            self._metrics.version_checks.labels("skipped").inc()
        return entry

    def holds(self, zone_id: str) -> bool:
        """Whether this process has the zone loaded (archived zones are dropped within the TTL)."""
        return zone_id in self._zones

    def load(self, zone_id: str) -> CachedZone:
        """Load a zone this process has not seen (blocking: call it off the event loop)."""
        entry = self._zones.get(zone_id)
        return entry if entry is not None else self._load(zone_id, "miss")

    def refresh_versions(self, conn: Connection) -> None:
        """The cross-process check: reload every cached zone whose version moved (monitor job)."""
        ids = list(self._zones)
        if not ids:
            return
        versions = repo.zone_versions(conn, ids)
        now = time.monotonic()
        for zid in ids:
            entry = self._zones.get(zid)
            if entry is None:
                continue
            version = versions.get(zid)
            if version is None:
                self.forget(zid)  # archived (in another process)
            elif version != entry.version:
                try:
                    self._load(zid, "changed")
                except (UnavailableError, NotFoundError) as exc:
                    log.error("zone %s not reloaded: %s", zid, exc.message)
            else:
                entry.checked_at = now
        self._metrics.version_checks.labels("done").inc(len(ids))

    def _load(self, zone_id: str, reason: str) -> CachedZone:
        with self._sessions() as s:
            found = repo.zone_with_active(s, zone_id)
            if found is None:
                self._zones.pop(zone_id, None)
                raise not_found(s, zone_id)  # never existed, or archived: when and by whom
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
        distrusted = zone.policy_distrusted_at is not None
        context = resolve(art, zone.mu_vector, active.mu if active is not None else None)
        return CachedZone(
            zone.id,
            zone.family,
            art,
            zone.version,
            active,
            time.monotonic(),
            zone.time_zone,
            distrusted,
            context,
            None if zone.policy_probation_at is None else zone.policy_probation_at.timestamp(),
            zone.policy_probation_count or 0,
            zone.integration or "direct",
        )

    def update_plant_context(self, zone_id: str, mu_vector: dict[str, object] | None) -> None:
        """After a telemetry commit in this process: the zone's policy reads the new estimate at once (other
        processes read it from the zone row at their next reload of the zone)."""
        with self._lock:
            old = self._zones.get(zone_id)
            if old is None or old.artefact is None or not old.artefact.plant_context:
                return
            mu = old.active.mu if old.active is not None else None
            self._zones[zone_id] = replace(old, plant_context=resolve(old.artefact, mu_vector, mu))

    def _store(self, entry: CachedZone) -> CachedZone:
        with self._lock:
            old = self._zones.get(entry.zone_id)
            if old is None or old.version <= entry.version:
                self._zones[entry.zone_id] = entry
                return entry
            return old

    def forget(self, zone_id: str) -> None:
        """Drop an archived zone (the next lookup re-reads the database and says when it was archived)
        and tell :attr:`on_archive` (the action path drops the zone's queued step records)."""
        with self._lock:
            self._zones.pop(zone_id, None)
        for hook in self.on_archive:
            hook(zone_id)

    def install(self, zone: Zone, rev: SpecRevision | None, generated: GeneratedPolicy | None) -> None:
        """After a commit in this process: serve the new state at once."""
        self._store(self.build(zone, rev, generated))
