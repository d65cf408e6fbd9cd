"""The control step: cached policy forward, the safety layer, metrics and the (queued) step record.

Nothing here touches the database: the policy comes from :class:`PolicyCache` (kept current by a
background job) and the step record is queued for the background writer. A repeated (zone, timestamp)
step gets its first answer back before anything else runs (:mod:`service.actions.replay`).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from starlette.concurrency import run_in_threadpool

from policy_artefact import Artefact
from service.actions.inputs import complete, readback
from service.actions.integration import Supervisory
from service.actions.recorder import StepRecorder
from service.actions.replay import StepReplay
from service.actions.safety import Band, Decision, SafetyLayer, check_observation
from service.actions.schemas import ActionRequest
from service.actions.series import KINDS, ZoneSeries
from service.errors import ON_INVALID_HINT, InvalidInputError, UnavailableError
from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache, ZoneNotCachedError
from service.settings import Settings
from service.zones.staleness import in_band


class ActionService:
    def __init__(
        self, cache: PolicyCache, settings: Settings, metrics: ServiceMetrics, recorder: StepRecorder
    ) -> None:
        self._cache, self._s, self._m, self._recorder = cache, settings, metrics, recorder
        self.safety = SafetyLayer(settings)
        self.replay = StepReplay()
        self.batch_gate = asyncio.Lock()  # batches are served one at a time (service.actions.routes)
        self.foreground = recorder.foreground  # interactive requests in flight go first (priority)
        self._zone_series: dict[str, ZoneSeries] = {}
        self._wiring: dict[Artefact, Supervisory] = {}  # per artefact (hashed by identity)
        cache.on_archive.append(self.forget)

    def forget(self, zone_id: str) -> None:
        """The zone was archived: its remembered answers, safety state and buffered step records go."""
        self.replay.forget(zone_id)
        self.safety.forget(zone_id)
        self._recorder.forget(zone_id)
        self._zone_series.pop(zone_id, None)

    async def serve(self, zone_id: str, req: ActionRequest) -> dict[str, Any]:
        """The control step from memory; only a zone this process has never seen is loaded (in a
        thread, and refused with 503 at once while the database is unreachable)."""
        try:
            return self.act(zone_id, req)
        except ZoneNotCachedError:
            if not self._cache.db_ok():
                raise UnavailableError(
                    f"zone {zone_id!r} is not loaded in this process and the database is unreachable",
                    "zone_id",
                ) from None
            await run_in_threadpool(self._cache.load, zone_id)
            return self.act(zone_id, req)

    def act(self, zone_id: str, req: ActionRequest) -> dict[str, Any]:
        """One control step; the result is the ``ActionOut`` shape as a plain dict, serialised by the route
        with orjson (the hot path skips a second pydantic pass). A step already served (same zone and
        timestamp) returns its first answer, marked ``replayed``: nothing advances, nothing is recorded."""
        t0 = time.perf_counter()
        entry = self._cache.get(zone_id)
        seen = self.replay.lookup(zone_id, req)
        if isinstance(seen, dict):
            self._m.step_replayed.inc()
            return seen
        art = entry.artefact
        if art is None:
            raise UnavailableError(f"the artefact of family {entry.family!r} is not loaded", "family")
        sup = self._supervisory(art) if entry.integration == "supervisory" else None
        if sup is not None:
            sup.check_request(req.observation)
        # previous-action observations: the setpoints this layer last served the zone, when recent
        last = self.safety.recent_setpoints(zone_id, req.timestamp) if art.previous_actions else None
        observation, derived = complete(
            art, req.observation, req.units, req.timestamp, entry.time_zone, last, entry.context_values,
            sup.measured if sup is not None else frozenset(),
        )  # fmt: skip
        check = check_observation(art, observation)
        on_invalid = req.on_invalid or self._s.actions_on_invalid
        if check.problems and on_invalid == "reject":
            raise InvalidInputError.of(check.problems, ON_INVALID_HINT)
        if seen is not None:
            self._m.step_conflicts.inc()
            raise seen  # the same (zone, timestamp) served before with another request: 409
        now = time.time()
        active = entry.active
        psi = active.psi if active is not None else {}
        self.safety.sync_trust(
            self.safety.zone(zone_id),
            entry.version,
            entry.policy_distrusted,
            entry.policy_probation_at,
            entry.policy_probation_count,
        )

        def policy() -> np.ndarray:
            assert active is not None
            gen = active.generated
            mean = gen.policy.mean(gen.normalise_obs(check.vector)).astype(np.float64)
            return art.act_low + (mean + 1.0) * 0.5 * (art.act_high - art.act_low)

        plant_runs = readback(art, req.observation, check.usable)
        d = self.safety.step(
            zone_id, art, check, psi, active is not None, req.timestamp, now, policy, plant_runs,
            sup is not None,
        )  # fmt: skip
        change = d.trust_change
        if change is not None:
            version = entry.version if change.version is None else change.version
            self._recorder.trust(zone_id, version, change, change.reason(self._s))
        compute_s = time.perf_counter() - t0
        series = self._series(zone_id, art.family)
        self._observe(series, d, check.usable, req, compute_s)
        self._observe_band(series, check.usable, d.bands)
        out_setpoints = dict(zip(art.action_names, d.setpoints.tolist(), strict=True))
        if sup is not None:
            out_setpoints = sup.written(
                out_setpoints, sup.loop_setpoint(psi, d.controller, self.safety.tuning.target_offset_c)
            )
        valid_until = req.timestamp + self._s.setpoint_validity_s
        t_v, h_v = d.temperature_violation, d.humidity_violation
        self._recorder.record(
            {
                "zone_id": zone_id,
                "t": req.timestamp,
                "received_at": now,
                "spec_id": active.spec_id if active else None,
                "policy_id": active.policy_id if active else None,
                "mode": d.controller,
                "reasons": ",".join(d.reasons),
                "overrides": ",".join(sorted({f"{o['kind']}:{o['action']}" for o in d.overrides})),
                "temperature_violation": t_v,
                "humidity_violation": h_v,
                "observation": {k: v for k, v in observation.items() if v is None or math.isfinite(v)},
                "action": out_setpoints,
                "compute_us": compute_s * 1e6,
                "meters": req.meters.model_dump(exclude_none=True) or None if req.meters else None,
                "valid_until": valid_until,
            }
        )
        ok = None if t_v is None and h_v is None else (t_v or 0.0) <= 0 and (h_v or 0.0) <= 0
        out: dict[str, Any] = {
            "zone_id": zone_id,
            "timestamp": req.timestamp,
            "mode": d.controller,
            "setpoints": out_setpoints,
            "integration": entry.integration,
            "policy_id": active.policy_id if active else None,
            "spec_id": active.spec_id if active else None,
            "revision": active.revision if active else None,
            "safety": {
                "acted": bool(d.reasons or d.overrides),
                "controller": d.controller,
                "fallback": d.controller == "fallback",
                "fallback_reasons": d.reasons,
                "overrides": d.overrides,
                "messages": d.messages,
                "handoff": d.handoff,
                "policy_distrusted": d.distrusted,
                "fallback_share": d.fallback_share,
            },
            "sla": {"temperature_violation": t_v, "humidity_violation": h_v, "ok": ok},
            "compute_us": compute_s * 1e6,
            "valid_until": valid_until,
            "derived": derived,
        }
        self.replay.remember(zone_id, req, out)
        return out

    def _supervisory(self, art: Artefact) -> Supervisory:
        """The artefact's supervisory wiring, derived once (a zone PUT checked that it has one)."""
        sup = self._wiring.get(art)
        if sup is None:
            sup = self._wiring[art] = Supervisory.of(art)
        return sup

    def _series(self, zone_id: str, family: str) -> ZoneSeries:
        series = self._zone_series.get(zone_id)
        if series is None or series.family != family:
            series = self._zone_series[zone_id] = ZoneSeries(self._m, zone_id, family)
        return series

    def _observe_band(
        self, series: ZoneSeries, usable: Mapping[str, float], bands: tuple[Band | None, Band | None]
    ) -> None:
        """Zone readings and SLA band edges, so a dashboard can draw temperature against the band."""
        for kind, band in zip(KINDS, bands, strict=True):
            if band is None:
                continue
            if band.reading in usable:
                series.set(series.reading[kind], usable[band.reading])
            series.set(series.band[kind, "low"], band.low)
            series.set(series.band[kind, "high"], band.high)

    def _observe(
        self,
        series: ZoneSeries,
        d: Decision,
        usable: dict[str, float],
        req: ActionRequest,
        compute_s: float,
    ) -> None:
        m, fam = self._m, series.family
        t_v, h_v = d.temperature_violation, d.humidity_violation
        series.latency.observe(compute_s)
        series.count(d.controller)
        for o in d.overrides:
            m.child(m.safety_overrides, fam, str(o["kind"]), str(o["action"])).inc()
        for r in d.reasons:
            m.child(m.safety_overrides, fam, "fallback", r).inc()
        if d.reasons:
            series.fallback_steps.inc()
        series.set(series.fallback, 1.0 if d.reasons else 0.0)
        series.set(series.fallback_share, d.fallback_share)
        series.set(series.distrusted, 1.0 if d.distrusted else 0.0)
        step_s = self._s.control_step_s
        for kind, v in (("temperature", t_v), ("humidity", h_v)):
            if v is not None:
                series.set(series.violation[kind], v)
                if v:
                    series.violation_total[kind].inc(v * step_s)
        m.zone_last_steps.seen(series.zone, time.time(), in_band(t_v, h_v))
        it = usable.get("it_power")
        meters = req.meters
        if meters is not None and it is not None and it > 0:
            if meters.hvac_power is not None:
                series.set(series.pue, (it + meters.hvac_power) / it)
            if meters.water is not None:
                series.set(series.wue, meters.water / (it * step_s / 3600.0))
