"""The control step: cached policy forward, the safety layer, metrics and the (queued) step record.

Nothing here touches the database: the policy comes from :class:`PolicyCache` (kept current by a
background job) and the step record is queued for the background writer.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from starlette.concurrency import run_in_threadpool

from policy_artefact import Artefact
from service.actions.fallback import FallbackGains, fallback_action
from service.actions.inputs import complete
from service.actions.recorder import StepRecorder
from service.actions.safety import check_observation, clamp_and_limit, sla_violation
from service.errors import InvalidInputError, UnavailableError
from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache, ZoneNotCachedError
from service.settings import Settings

REANCHOR_STEPS = 3  # zone clock: consecutive agreeing steps behind it that re-anchor it


@dataclass
class ZoneState:
    """What one process remembers of a zone between steps (rate limits, fallback PI, SLA latch)."""

    last_action: np.ndarray | None = None
    last_t: float | None = None
    integral: float = 0.0
    sla_latched: bool = False
    behind_t: float | None = None  # zone clock: the last step that was behind the zone's newest time
    behind_n: int = 0  # how many consecutive such steps agree with each other


class ActionService:
    def __init__(
        self, cache: PolicyCache, settings: Settings, metrics: ServiceMetrics, recorder: StepRecorder
    ) -> None:
        self._cache, self._s, self._m, self._recorder = cache, settings, metrics, recorder
        self._state: dict[str, ZoneState] = {}
        self._gains = FallbackGains(
            settings.fallback_kp,
            settings.fallback_ki,
            settings.fallback_target_offset_c,
            settings.fallback_humidity_gain,
        )

    async def serve(self, zone_id: str, req: Any) -> dict[str, Any]:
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

    def act(self, zone_id: str, req: Any) -> dict[str, Any]:
        t0 = time.perf_counter()
        entry = self._cache.get(zone_id)
        art = entry.artefact
        if art is None:
            raise UnavailableError(f"the artefact of family {entry.family!r} is not loaded", "family")
        observation, derived = complete(art, req.observation, req.units, req.timestamp, entry.time_zone)
        check = check_observation(art, observation)
        on_invalid = req.on_invalid or self._s.actions_on_invalid
        if check.problems and on_invalid == "reject":
            _, where, message = check.problems[0]
            more = f" (+{len(check.problems) - 1} more)" if len(check.problems) > 1 else ""
            raise InvalidInputError(message + more, where)
        reasons = list(dict.fromkeys(p[0] for p in check.problems))
        messages = [p[2] for p in check.problems]
        now = time.time()
        state = self._state.setdefault(zone_id, ZoneState())
        stale = self._staleness(state, req.timestamp, now)
        if stale is not None:
            reasons.append("stale")
            messages.append(stale)
        active = entry.active
        psi = active.psi if active is not None else {}
        t_v, h_v = sla_violation(art, check.usable, psi)
        if self._sla_fallback(state, t_v, h_v):
            reasons.append("sla_violation")
            messages.append(
                f"the zone is outside its SLA band by more than the margin (temperature "
                f"{t_v if t_v is not None else 0:.2f} C, humidity {h_v if h_v is not None else 0:.2f} %RH)"
            )
        if active is None:
            reasons.append("no_policy")
            messages.append(f"zone {zone_id!r} has no active spec; post one to /v1/zones/{zone_id}/specs")
        if reasons:
            setpoints, state.integral = fallback_action(art, check.usable, psi, state.integral, self._gains)
            setpoints, overrides = clamp_and_limit(art, setpoints, None, None)
        else:
            state.integral = 0.0
            gen = active.generated
            mean = gen.policy.mean(gen.normalise_obs(check.vector)).astype(np.float64)
            requested = art.act_low + (mean + 1.0) * 0.5 * (art.act_high - art.act_low)
            limit = state.last_t is not None and req.timestamp - state.last_t <= 2 * self._s.control_step_s
            max_step = self._s.rate_limit_fraction * (art.act_high - art.act_low)
            setpoints, overrides = clamp_and_limit(
                art, requested, state.last_action if limit else None, max_step
            )
        state.last_action = setpoints
        state.last_t = req.timestamp if state.last_t is None else max(state.last_t, req.timestamp)
        compute_s = time.perf_counter() - t0
        mode = "fallback" if reasons else "policy"
        self._observe(art, zone_id, mode, reasons, overrides, t_v, h_v, check.usable, req, compute_s)
        self._observe_band(art, zone_id, check.usable, psi)
        out_setpoints = dict(zip(art.action_names, setpoints.tolist(), strict=True))
        valid_until = req.timestamp + self._s.setpoint_validity_s
        self._recorder.record(
            {
                "zone_id": zone_id,
                "t": req.timestamp,
                "received_at": now,
                "spec_id": active.spec_id if active else None,
                "policy_id": active.policy_id if active else None,
                "mode": mode,
                "reasons": ",".join(reasons),
                "temperature_violation": t_v,
                "humidity_violation": h_v,
                "observation": {k: v for k, v in observation.items() if v is None or np.isfinite(v)},
                "action": out_setpoints,
                "compute_us": compute_s * 1e6,
                "meters": req.meters.model_dump(exclude_none=True) or None if req.meters else None,
                "valid_until": valid_until,
            }
        )
        ok = None if t_v is None and h_v is None else (t_v or 0.0) <= 0 and (h_v or 0.0) <= 0
        return {
            "zone_id": zone_id,
            "timestamp": req.timestamp,
            "mode": mode,
            "setpoints": out_setpoints,
            "policy_id": active.policy_id if active else None,
            "spec_id": active.spec_id if active else None,
            "revision": active.revision if active else None,
            "safety": {
                "acted": bool(reasons or overrides),
                "fallback": bool(reasons),
                "fallback_reasons": reasons,
                "overrides": overrides,
                "messages": messages,
            },
            "sla": {"temperature_violation": t_v, "humidity_violation": h_v, "ok": ok},
            "compute_us": compute_s * 1e6,
            "valid_until": valid_until,
            "derived": derived,
        }

    def _staleness(self, state: ZoneState, ts: float, now: float) -> str | None:
        """Why the observation is stale, or None. ``server`` clock: its age against the wall clock.
        ``zone`` clock: its age against the zone's newest timestamp; when the zone clock was pushed ahead
        by one bad timestamp, :data:`REANCHOR_STEPS` consecutive steps that agree with each other (in
        order, less than ``stale_after_s`` apart) re-anchor it instead of pinning the zone in fallback."""
        s = self._s
        if s.staleness_clock == "server":
            age = now - ts
            if age > s.stale_after_s or -age > s.max_clock_skew_s:
                return (
                    f"timestamp is {age:+.0f} s from the server clock (stale after {s.stale_after_s:g} s, "
                    f"future skew {s.max_clock_skew_s:g} s)"
                )
            return None
        if state.last_t is None or state.last_t - ts <= s.stale_after_s:
            state.behind_t, state.behind_n = None, 0
            return None
        if state.behind_t is not None and 0 <= ts - state.behind_t <= s.stale_after_s:
            state.behind_n += 1
        else:
            state.behind_n = 1
        state.behind_t = ts
        if state.behind_n >= REANCHOR_STEPS:
            state.last_t, state.behind_t, state.behind_n = ts, None, 0
            return None
        return (
            f"timestamp is {state.last_t - ts:.0f} s older than the zone's newest observation (stale "
            f"after {s.stale_after_s:g} s; {REANCHOR_STEPS - state.behind_n} more consecutive steps like "
            "this re-anchor the zone clock)"
        )

    def _sla_fallback(self, state: ZoneState, t_v: float | None, h_v: float | None) -> bool:
        """Enter when a band is exceeded by more than its margin; stay until the zone is back in band."""
        t_v, h_v = t_v or 0.0, h_v or 0.0
        if t_v > self._s.sla_fallback_margin_c or h_v > self._s.sla_fallback_margin_rh:
            state.sla_latched = True
        elif t_v <= 0 and h_v <= 0:
            state.sla_latched = False
        return state.sla_latched

    def _observe_band(
        self, art: Artefact, zone_id: str, usable: Mapping[str, float], psi: Mapping[str, float]
    ) -> None:
        """Zone readings and SLA band edges, so a dashboard can draw temperature against the band."""
        zone, sla = self._m.zone(zone_id), art.manifest.get("sla", {})
        for kind, reading, setpoint, band in (
            ("temperature", "zone_air_temperature", "temperature_setpoint", "temperature_band"),
            ("humidity", "zone_relative_humidity", "humidity_setpoint", "humidity_band"),
        ):
            if reading in usable:
                self._m.zone_reading.labels(zone, kind).set(usable[reading])
            if setpoint in psi and band in sla:
                self._m.zone_band.labels(zone, kind, "low").set(psi[setpoint] - float(sla[band]))
                self._m.zone_band.labels(zone, kind, "high").set(psi[setpoint] + float(sla[band]))

    def _observe(
        self,
        art: Artefact,
        zone_id: str,
        mode: str,
        reasons: list[str],
        overrides: list[dict[str, Any]],
        t_v: float | None,
        h_v: float | None,
        usable: dict[str, float],
        req: Any,
        compute_s: float,
    ) -> None:
        m, fam, zone = self._m, art.family, self._m.zone(zone_id)
        m.action_latency.labels(fam).observe(compute_s)
        m.actions.labels(fam, mode).inc()
        for o in overrides:
            m.safety_overrides.labels(fam, o["kind"], o["action"]).inc()
        for r in reasons:
            m.safety_overrides.labels(fam, "fallback", r).inc()
        if reasons:
            m.fallback_steps.labels(fam).inc()
        m.zone_fallback.labels(zone).set(1.0 if reasons else 0.0)
        step_h = self._s.control_step_s / 3600.0
        for kind, v in (("temperature", t_v), ("humidity", h_v)):
            if v is not None:
                m.zone_violation.labels(zone, kind).set(v)
                m.zone_violation_total.labels(zone, kind).inc(v * self._s.control_step_s)
        if t_v is not None or h_v is not None:
            m.zone_sla_ok.labels(zone).set(1.0 if (t_v or 0) <= 0 and (h_v or 0) <= 0 else 0.0)
        it = usable.get("it_power")
        meters = req.meters
        if meters is not None and it is not None and it > 0:
            if meters.hvac_power is not None:
                m.zone_pue.labels(zone).set((it + meters.hvac_power) / it)
            if meters.water is not None:
                m.zone_wue.labels(zone).set(meters.water / (it * step_h))
