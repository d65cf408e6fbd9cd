"""The BMS emulator: steps zones of the simulated plant against the service on an accelerated clock.

Every 15-minute step and zone: apply the scenario's events, read the plant's sensors (with any sensor
fault), post telemetry, ask the service for setpoints, apply them to the plant, record what happened.
`mode="retrain"` is the paper's retraining baseline: the zone's telemetry-driven regeneration is off and
every new specification reaches the service only after `retrain_window_days`, as when a DRL policy must
be retrained for it (EvoReward); the old policy stays in charge meanwhile.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any, Literal

import numpy as np

from plant.bms.client import ServiceClient
from plant.bms.failsafe import Failsafe
from plant.bms.scenario import Event, Scenario, ZoneScenario
from plant.bms.wiring import integration_of, write_setpoints
from plant.core import DCManager
from policy_artefact.previous_action import previous_name

log = logging.getLogger("plant.bms")


def readback_points(
    families: Mapping[str, Any], family: str, action_names: Sequence[str]
) -> list[tuple[int, str]]:
    """(action index, observation name) of the previous-action observations family `family`'s artefact
    reads, from a `GET /v1/families` answer: the active setpoints a BMS reads back and sends with each
    reading, so the service starts a zone's first step (and one after an outage) from what the plant runs."""
    observed = {o["name"] for f in families["families"] if f["family"] == family for o in f["observations"]}
    return [(j, n) for j, a in enumerate(action_names) if (n := previous_name(a)) in observed]


EPOCH = datetime(2026, 1, 1, tzinfo=UTC)
CLOCK_FIX = (
    "the emulator's simulated clock runs faster than the wall clock, and a service on the default "
    "DCOPILOT_STALENESS_CLOCK=server judges each timestamp against its own clock; start the service with "
    "DCOPILOT_STALENESS_CLOCK=zone (as docker/docker-compose.yml does), or emulate in real time with "
    "--step-wall-s 900"
)
STALE_LAG_S = 7200.0  # a `stale` gateway fault delivers readings this old
TELEMETRY_FIELDS = ("it_power", "workload_utilisation", "zone_air_temperature", "zone_relative_humidity")
TELEMETRY_EXTRA = (
    "zone_air_temperature",
    "zone_relative_humidity",
    "supply_air_temperature",
    "outdoor_dry_bulb",
    "previous_airflow_fraction",  # the fan's airflow over the step just ended (a supervisory zone's loop's)
)
TELEMETRY_METRICS = ("hvac_power", "water")
EmulatorMode = Literal["dcopilot", "retrain"]  # DCoPilot's policy, or the retraining baseline


@dataclass
class EventRecord:
    """What became of one event: when the plant changed, when the service's new policy took over."""

    event: Event
    wall_start: float
    policy_before: str | None
    new_policy: str | None = None
    active_step: int | None = None
    wall_active: float | None = None

    @property
    def sim_latency_h(self) -> float | None:
        return None if self.active_step is None else (self.active_step - self.event.step) / 4.0

    @property
    def wall_latency_s(self) -> float | None:
        return None if self.wall_active is None else self.wall_active - self.wall_start


@dataclass
class ZoneRun:
    spec: ZoneScenario
    sim: DCManager
    zone_id: str
    policy_id: str | None = None
    prev_utilisation: float | None = None
    last_obs: dict[str, float] = field(default_factory=dict)
    last_metrics: dict[str, float] = field(default_factory=dict)
    pending: list[tuple[int, Event]] = field(default_factory=list)  # delayed specs (retrain mode)
    faults: list[Event] = field(default_factory=list)
    open_events: list[EventRecord] = field(default_factory=list)
    failsafe: Failsafe | None = None  # what the BMS does without an answer (hold, then the local law)
    # (action index, previous-action observation) the BMS reads back and sends (readback_points)
    readback: list[tuple[int, str]] = field(default_factory=list)

    @property
    def psi(self) -> dict[str, float]:
        """The SLA the plant is judged by (changes at an SLA event, whatever the service knows)."""
        return self.sim.psi[0]


@dataclass
class RunResult:
    scenario: Scenario
    mode: str
    rows: list[dict[str, Any]]
    events: list[EventRecord]
    wall_s: float
    retries: int
    outage_s: float
    # steps the service served as `stale` although the emulator sent a current reading (no `stale` fault):
    # the service judges the accelerated clock against its wall clock (see summary.clock_warning)
    clock_stale_steps: int = 0


def zone_id_for(z: ZoneScenario, mode: str) -> str:
    return z.id if mode == "dcopilot" else f"{z.id}-{mode}"


class Emulator:
    """Runs one scenario against the service behind `client`."""

    def __init__(
        self,
        scenario: Scenario,
        client: ServiceClient,
        mode: EmulatorMode = "dcopilot",
        retrain_window_days: float = 3.0,
        step_wall_s: float = 0.0,
        restart_service: Callable[[], None] | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> None:
        self.sc, self.client, self.mode = scenario, client, mode
        self.window_steps = round(retrain_window_days * 96)
        self.step_wall_s = step_wall_s
        self.restart_service = restart_service
        self.progress = progress
        self.zones: list[ZoneRun] = []
        self.records: list[EventRecord] = []
        self.outage_until = -1  # steps before this one cannot reach the service (network_outage)
        self.clock_stale_steps = 0

    # --- set-up -------------------------------------------------------------------------------------------
    def _commission(self) -> None:
        rng = np.random.default_rng(self.sc.seed)
        families = self.client.families()
        for z in self.sc.zones:
            sim = DCManager(z.family, [z.mu], [z.psi], days=self.sc.days + 1, start_day=self.sc.start_day,
                            variant=z.variant)  # fmt: skip
            sim.reset_one(0, np.random.default_rng(rng.integers(2**32)))
            zid = zone_id_for(z, self.mode)
            out = self.client.put_zone(
                zid, z.family, z.mu, z.psi, auto_mu=self.mode == "dcopilot", integration=integration_of(sim)
            )
            run = ZoneRun(spec=z, sim=sim, zone_id=zid, failsafe=Failsafe(z.family))
            run.readback = readback_points(families, z.family, sim.spec.action_names)
            run.policy_id = _active_policy(out)
            self.zones.append(run)
            log.info("zone %s (family %s) commissioned: mu %s psi %s policy %s", zid, z.family, z.mu, z.psi,
                     run.policy_id)  # fmt: skip

    # --- events -------------------------------------------------------------------------------------------
    def _apply_events(self, step: int) -> None:
        for ev in (e for e in self.sc.events if e.step == step):
            log.info("[%s] event: %s", self.mode, ev.label())
            if ev.type == "network_outage":
                self.outage_until = step + ev.steps
                log.info(
                    "[%s] network outage: no request reaches the service for %g h", self.mode, ev.steps / 4
                )
                continue
            if ev.type == "service_restart":
                if self.restart_service is None:
                    log.warning("service_restart: this runner does not manage the service; skipped")
                else:
                    self.restart_service()
                continue
            run = next(r for r in self.zones if r.spec.id == ev.zone)
            if ev.type == "sensor_fault":
                run.faults.append(ev)
                continue
            rec = EventRecord(ev, time.monotonic(), run.policy_id)
            self.records.append(rec)
            run.open_events.append(rec)
            if ev.type == "server_installation":
                run.sim.set_mu(0, ev.mu)  # the plant changes; the service must find out from telemetry
            else:
                run.sim.set_psi(0, ev.psi)  # the SLA the plant is judged by changes now
            if self.mode == "retrain":
                run.pending.append((step + self.window_steps, ev))
            elif ev.type == "sla_change":
                self._post_spec(run, ev)
        for run in self.zones:
            for due, ev in [p for p in run.pending if p[0] == step]:
                run.pending.remove((due, ev))
                log.info(
                    "[retrain] retrained policy for '%s' arrives after %.1f days",
                    ev.label(),
                    self.window_steps / 96,
                )
                self._post_spec(run, ev)

    def _post_spec(self, run: ZoneRun, ev: Event) -> None:
        mu = ev.mu if ev.type == "server_installation" else None
        reason = ev.reason or ev.label()
        out = self.client.post_spec(run.zone_id, psi=ev.psi, mu=mu, reason=reason)
        gen_us = out.get("generation_us")
        log.info("  spec posted: policy %s, generated in %s, inside envelope: %s", out.get("policy_id"),
                 "-" if gen_us is None else f"{gen_us / 1000:.2f} ms", out.get("inside_envelope"))  # fmt: skip

    # --- one step -----------------------------------------------------------------------------------------
    def _sensors(self, run: ZoneRun, step: int) -> dict[str, float | None]:
        fs = run.sim.spec
        obs: dict[str, float | None] = dict(
            zip(fs.obs_names, map(float, run.sim.physical_obs()[0]), strict=True)
        )
        for f in list(run.faults):
            if step >= f.step + f.steps:
                run.faults.remove(f)
                log.info("[%s] sensor %s of %s recovered", self.mode, f.field, run.zone_id)
                continue
            assert f.field is not None
            if f.mode == "stale":  # handled in _step_zone: the whole reading is old
                continue
            if f.mode == "missing":
                obs[f.field] = None
            elif f.mode == "stuck":
                obs[f.field] = run.last_obs.get(f.field, obs[f.field])
            else:  # a failed transmitter: half a span above the physical range
                var = next(v for v in fs.observations if v.name == f.field)
                obs[f.field] = var.high + 0.5 * (var.high - var.low)
        return obs

    def _step_zone(self, run: ZoneRun, step: int, now: datetime) -> dict[str, Any]:
        fs = run.sim.spec
        stamp = now.timestamp()
        obs = self._sensors(run, step)
        obs.update({name: float(run.sim.prev_actions[0, j]) for j, name in run.readback})
        stale_fault = any(f.mode == "stale" for f in run.faults)
        if stale_fault:
            stamp -= STALE_LAG_S
        # telemetry carries only readings inside their physical range (a BMS drops failed meters there);
        # the action request carries everything and the service's safety layer judges it
        ok = {
            v.name: val
            for v in fs.observations
            if (val := obs[v.name]) is not None and v.low <= val <= v.high
        }
        # the IT power reading is the mean over the step just ended, whose utilisation the scheduler reported
        # one step ago: telemetry pairs the two (the observation's utilisation is the step about to start)
        reachable = step >= self.outage_until
        if reachable and "it_power" in ok and run.prev_utilisation is not None:
            extra = {k: ok[k] for k in TELEMETRY_EXTRA if k in ok}
            # metered points (scenario `meters`): the plant's value over the step just ended, as the IT power
            extra.update(
                {k: v for k in run.spec.meters if math.isfinite(v := run.last_metrics.get(k, math.nan))}
            )
            self.client.post_telemetry(run.zone_id, stamp, ok["it_power"], run.prev_utilisation, extra)
        run.prev_utilisation = ok.get("workload_utilisation")
        meters = {k: run.last_metrics[k] for k in TELEMETRY_METRICS if k in run.last_metrics}
        t0 = time.perf_counter()
        resp: dict[str, Any] = {}
        if reachable:
            try:
                resp = self.client.post_action(run.zone_id, stamp, obs, meters)
            except ConnectionError as exc:  # past the client's retry budget: the BMS's failsafe takes over
                log.warning("[%s] zone %s: no answer (%s); failsafe", self.mode, run.zone_id, exc)
        action_ms = 1e3 * (time.perf_counter() - t0)
        assert run.failsafe is not None
        if resp:
            setpoints, source = resp.get("setpoints", {}), "service"
            run.failsafe.answered(setpoints, resp.get("valid_until"))
        else:
            setpoints, source = run.failsafe.no_answer(stamp, obs, run.psi)
        write_setpoints(run.sim, [setpoints])
        m = {k: float(v[0]) for k, v in run.sim.step().items()}
        run.last_obs = {k: v for k, v in obs.items() if v is not None}
        run.last_metrics = m
        policy = resp.get("policy_id")  # None while the fallback controller is in charge
        if policy is not None and policy != run.policy_id:
            for rec in run.open_events:
                rec.new_policy, rec.active_step, rec.wall_active = policy, step, time.monotonic()
                log.info("[%s] zone %s: new policy %s active %.2f h (sim) / %.2f s (wall) after '%s'", self.mode,
                         run.zone_id, policy, rec.sim_latency_h, rec.wall_latency_s, rec.event.label())  # fmt: skip
            run.open_events.clear()
            run.policy_id = policy
        safety = resp.get("safety") or {}
        if "stale" in (safety.get("fallback_reasons") or []) and not stale_fault:
            if not self.clock_stale_steps:
                log.warning("[%s] zone %s: the service calls a current reading stale: %s", self.mode,
                            run.zone_id, CLOCK_FIX)  # fmt: skip
            self.clock_stale_steps += 1
        sp = run.psi["temperature_setpoint"]
        band = fs.sla["temperature_band"]
        row: dict[str, Any] = {
            "step": step,
            "day": step / 96.0,
            "timestamp": now.isoformat(),
            "mode": self.mode,
            "zone": run.zone_id,
            "scenario_zone": run.spec.id,
            "family": fs.name,
            "server_units": run.sim.mu[0]["server_units"],
            "temperature_setpoint": sp,
            "band_low": sp - band,
            "band_high": sp + band,
            "policy_id": policy,
            "active_policy_id": run.policy_id,
            "setpoint_source": source,  # service | held (until valid_until) | local_fallback
            "revision": resp.get("revision"),
            "safety_acted": bool(safety.get("acted", False)),
            "safety_reason": ";".join(safety.get("fallback_reasons") or []),
            "fallback": bool(safety.get("fallback", False)),
            "action_ms": action_ms,
            "service_compute_us": resp.get("compute_us"),
            "service_temperature_violation": (resp.get("sla") or {}).get("temperature_violation"),
            **{f"obs_{k}": (math.nan if v is None else v) for k, v in obs.items() if k in TELEMETRY_FIELDS},
            **{f"act_{n}": float(run.sim.applied_actions[0, j]) for j, n in enumerate(fs.action_names)},
            **{k: m[k] for k in (
                "zone_air_temperature", "zone_relative_humidity", "temperature_violation", "humidity_violation",
                "temperature_error", "it_power", "hvac_power", "water", "it_energy", "hvac_energy", "pue", "wue")},
        }  # fmt: skip
        if "humidity_setpoint" in run.psi:
            row["humidity_setpoint"] = run.psi["humidity_setpoint"]
        return row

    # --- the run ------------------------------------------------------------------------------------------
    def run(self) -> RunResult:
        t_start = time.monotonic()
        retries0, outage0 = self.client.stats.retries, self.client.stats.outage_s
        self._commission()
        rows: list[dict[str, Any]] = []
        base = EPOCH + timedelta(days=self.sc.start_day)
        for step in range(self.sc.steps):
            tick = time.monotonic()
            self._apply_events(step)
            now = base + timedelta(minutes=15 * step)
            for run in self.zones:
                rows.append(self._step_zone(run, step, now))
            if self.progress:
                self.progress(step + 1, self.sc.steps)
            if self.step_wall_s > 0:
                time.sleep(max(0.0, self.step_wall_s - (time.monotonic() - tick)))
        return RunResult(
            self.sc,
            self.mode,
            rows,
            self.records,
            time.monotonic() - t_start,
            self.client.stats.retries - retries0,
            self.client.stats.outage_s - outage0,
            self.clock_stale_steps,
        )


def _active_policy(zone: dict[str, Any]) -> str | None:
    return zone.get("active_policy_id")
