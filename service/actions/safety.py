"""The safety layer, in one place with its state: what stands between a generated policy and the plant.

Per step and zone (:meth:`SafetyLayer.step`):

1. **Observation checks** (stateless): unknown names raise; missing, non-finite or out-of-range readings
   and stale timestamps put the fallback in charge for that step.
2. **Hand-off with hysteresis**: the zone goes from the policy to the fallback when it is outside its SLA
   band by more than ``handoff_enter_margin_c`` (or the humidity analogue) on ``handoff_enter_steps``
   consecutive steps, or by more than ``handoff_enter_now_margin_c`` on one (a single noisy or lagging
   reading past the margin is not a hand-off: at the 27 C corner of ``z1-sensors``, 0.15 K noise on a zone
   the envelope held 0.1 C inside its edge crossed the margin every few hours and each crossing cost
   9-12 steps of fallback); it goes back to the policy only after ``handoff_return_steps`` consecutive steps
   inside the band by at least ``handoff_return_margin_c``.
3. **Policy distrust**: when the fallback served (for the SLA) more than ``distrust_share`` of the
   control steps of the last ``distrust_window_s``, the zone stays on the fallback until an operator
   re-enables the policy or a new spec revision is activated. The flag lives in the zone row (shared by
   every process); this process sets it locally at once and writes it asynchronously.
4. **The fallback law** (:mod:`policy_artefact.fallback_law`, the same code the emulator runs) starts
   from the setpoints last applied (bumpless).
5. **Policy filter**: the policy's setpoints are kept out of moves that the measured coil temperature rise
   predicts would take the zone past ``envelope_margin_c`` inside its band edge (``envelope``), clamped
   to the actuator bounds (``clamp``) and rate limited (``rate_limit``).

Names come from the artefact manifest (``control_roles``, defaults in the contract), targets from the
zone's psi and the manifest's SLA bands; nothing here names a family's variables.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policy_artefact import Artefact
from policy_artefact.fallback_law import (
    ActionLayout,
    FallbackState,
    FallbackTuning,
    LawInputs,
    clip_float,
    control_roles,
    fallback_step,
)
from service import consistency
from service.errors import InvalidInputError
from service.settings import Settings
from service.units import unit_hint

REANCHOR_STEPS = 3  # zone clock: consecutive agreeing steps behind it that re-anchor it
SUPPLY_HEADROOM_C = 1.0  # envelope: below this much supply-air headroom the policy may not cut airflow
COIL_SHORT_C = 0.5  # envelope: supply air this far above its last setpoint = the coil is at its reach
SLA_REASONS = ("sla_violation", "recovering")  # the steps that count towards the distrust share
RECENT_STEPS = 2  # the last served setpoints describe the plant for this many control steps


@dataclass
class ObservationCheck:
    vector: np.ndarray  # manifest order; unusable readings hold the bound mid-point
    usable: dict[str, float]
    problems: list[tuple[str, str, str]] = field(default_factory=list)  # (reason, field, message)


def check_observation(art: Artefact, observation: Mapping[str, float | None]) -> ObservationCheck:
    """Unknown names raise (a contract error); missing / non-finite / out-of-range readings are listed."""
    unknown = sorted(set(observation) - _obs_constants(art)[4])
    if unknown:
        raise InvalidInputError(
            f"observation has unknown name(s) {unknown}; family {art.family!r} observes {art.obs_names}",
            f"observation.{unknown[0]}",
        )
    mid, lows, highs, names, _ = _obs_constants(art)
    vec = mid.copy()
    out = ObservationCheck(vec, {})
    units = art.manifest["observations"]
    for i, name in enumerate(names):
        x = observation.get(name)
        lo, hi = lows[i], highs[i]
        if x is not None and lo <= x <= hi:  # the common case first, with no message built
            vec[i] = x
            out.usable[name] = float(x)
            continue
        unit = units[i]["unit"]
        where = f"observation.{name}"
        rng = f"[{lo:g}, {hi:g}] {unit}"
        if x is None:
            out.problems.append(("missing", where, f"{where} is missing; send a number in {rng}"))
        elif not math.isfinite(x):
            out.problems.append(("non_finite", where, f"{where}={x} must be a finite number in {rng}"))
        elif not lo <= x <= hi:
            hint = unit_hint(name, x, unit, lo, hi)
            out.problems.append(
                ("out_of_range", where, f"{where}={x:g} is outside the plausible range {rng}{hint}")
            )
        else:
            vec[i] = x
            out.usable[name] = float(x)
    out.problems.extend(consistency.problems(out.usable))  # dry-bulb >= wet-bulb >= dew point
    return out


_OBS_CONSTANTS: dict[int, tuple[Artefact, tuple[Any, ...]]] = {}


def _obs_constants(art: Artefact) -> tuple[Any, ...]:
    """(bound mid-points, lows and highs as Python floats, names, name set) of an artefact, computed once
    (the entry holds the artefact, so its id cannot be reused while the entry lives)."""
    hit = _OBS_CONSTANTS.get(id(art))
    if hit is None or hit[0] is not art:
        consts = (
            0.5 * (art.obs_low + art.obs_high),
            art.obs_low.tolist(),
            art.obs_high.tolist(),
            tuple(art.obs_names),
            frozenset(art.obs_names),
        )
        hit = _OBS_CONSTANTS[id(art)] = (art, consts)
    return hit[1]


@dataclass(frozen=True)
class Band:
    """One SLA band of the zone: reading name, the interval and how far outside it the reading is."""

    reading: str
    low: float
    high: float

    def violation(self, x: float | None) -> float | None:
        return None if x is None else max(0.0, x - self.high, self.low - x)

    def inside_by(self, x: float | None, margin: float) -> bool:
        return x is not None and self.low + margin <= x <= self.high - margin


@dataclass
class Controls:
    """What the layer knows of an artefact's variables: roles, the action layout, the SLA bands."""

    roles: dict[str, str]
    layout: ActionLayout
    low: list[float]  # actuator bounds as Python floats (the per-step arithmetic runs on floats)
    high: list[float]

    @classmethod
    def of(cls, art: Artefact) -> Controls:
        roles = control_roles(art.manifest)
        layout = ActionLayout.build(art.action_names, art.act_low, art.act_high, art.act_conservative, roles)
        return cls(roles, layout, art.act_low.tolist(), art.act_high.tolist())

    def bands(self, art: Artefact, psi: Mapping[str, float]) -> tuple[Band | None, Band | None]:
        sla, r = art.manifest.get("sla", {}), self.roles
        out: list[Band | None] = []
        for reading, setpoint, band in (
            ("zone_temperature", "temperature_setpoint", "temperature_band"),
            ("zone_humidity", "humidity_setpoint", "humidity_band"),
        ):
            sp, width = psi.get(r[setpoint]), sla.get(r[band])
            if sp is not None and width is not None and r[reading] in art.obs_names:
                out.append(Band(r[reading], sp - float(width), sp + float(width)))
            else:
                out.append(None)
        return out[0], out[1]


@dataclass
class ZoneSafety:
    """What one process remembers of a zone between steps."""

    last_action: np.ndarray | None = None
    prev_action: np.ndarray | None = None  # the setpoints applied the step before last
    last_t: float | None = None
    behind_t: float | None = None  # zone clock: the last step that was behind the zone's newest time
    behind_n: int = 0  # how many consecutive such steps agree with each other
    jumped_from: float | None = None  # zone clock: its time before its last jump ahead (a possible slip)
    law: FallbackState | None = None  # the fallback law's state while it is in charge
    on_fallback: bool = False  # the SLA hand-off latch
    in_band_steps: int = 0
    outside_steps: int = 0  # consecutive steps outside the band by more than the enter margin
    history: collections.deque[tuple[float, bool]] = field(default_factory=collections.deque)
    history_fallbacks: int = 0  # how many entries of history are True (a running count: O(1) per step)
    distrusted: bool = False
    version: int | None = None  # the zone version the trust state was read at
    coil_hold: bool = False  # envelope: the other actuators stepped to the safe side for a short coil


@dataclass
class Decision:
    """One step's outcome: the setpoints and why they are what they are."""

    setpoints: np.ndarray
    controller: str  # policy | fallback
    reasons: list[str]
    messages: list[str]
    overrides: list[dict[str, float | str]]
    temperature_violation: float | None
    humidity_violation: float | None
    fallback_share: float
    distrusted: bool
    newly_distrusted: bool
    handoff: dict[str, Any]
    bands: tuple[Band | None, Band | None]  # the zone's SLA bands this step (temperature, humidity)


class SafetyLayer:
    """Per-process safety state of every zone this process serves, and the step decision."""

    def __init__(self, settings: Settings) -> None:
        self._s = settings
        self._zones: dict[str, ZoneSafety] = {}
        self._controls: dict[int, tuple[Artefact, Controls]] = {}
        self.tuning = FallbackTuning(
            gain=settings.fallback_gain,
            damping=settings.fallback_damping,
            max_supply_step_c=settings.fallback_max_supply_step_c,
            target_offset_c=settings.fallback_target_offset_c,
            cooling_fade_start_c=settings.fallback_cooling_fade_start_c,
            humidity_gain=settings.fallback_humidity_gain,
            humidity_damping=settings.fallback_humidity_damping,
            humidity_target_offset_rh=settings.fallback_humidity_target_offset_rh,
        )
        self.window_steps = max(1, round(settings.distrust_window_s / settings.control_step_s))

    def controls(self, art: Artefact) -> Controls:
        """The artefact's controls, computed once; the entry holds the artefact, so a reloaded artefact
        can never be served another one's bounds through a reused id."""
        hit = self._controls.get(id(art))
        if hit is None or hit[0] is not art:
            hit = self._controls[id(art)] = (art, Controls.of(art))
        return hit[1]

    def zone(self, zone_id: str) -> ZoneSafety:
        return self._zones.setdefault(zone_id, ZoneSafety())

    def recent(self, state: ZoneSafety, timestamp: float) -> bool:
        """Whether the zone's last served setpoints still describe the plant at ``timestamp``: served
        within :data:`RECENT_STEPS` control steps (the one rule for ``last_action``)."""
        return state.last_t is not None and timestamp - state.last_t <= RECENT_STEPS * self._s.control_step_s

    def recent_setpoints(self, zone_id: str, timestamp: float) -> np.ndarray | None:
        """The setpoints last served the zone (policy or fallback, after the safety layer) if recent at
        ``timestamp``, else None; what a previous-action observation is filled with."""
        state = self._zones.get(zone_id)
        if state is None or state.last_action is None or not self.recent(state, timestamp):
            return None
        return state.last_action

    def sync_trust(self, state: ZoneSafety, version: int, distrusted: bool) -> None:
        """Adopt the zone row's trust flag when its version moves (re-enable, new revision, another process)."""
        if state.version == version:
            return
        state.version = version
        if state.distrusted and not distrusted:
            state.history.clear()
            state.history_fallbacks = 0
            state.on_fallback, state.in_band_steps = False, 0
        state.distrusted = distrusted

    def step(
        self,
        zone_id: str,
        art: Artefact,
        check: ObservationCheck,
        psi: Mapping[str, float],
        has_policy: bool,
        timestamp: float,
        now: float,
        policy: Callable[[], np.ndarray],
        readback: Mapping[int, float] | None = None,
    ) -> Decision:
        """Decide who acts this step and with which setpoints; ``policy()`` is called only if it acts.
        ``readback``: action index -> the setpoint the plant runs now, as the client read it back (the
        previous-action observations it sent itself); used when the layer has no recent setpoint of its own."""
        s, state, ctl = self._s, self.zone(zone_id), self.controls(art)
        reasons = list(dict.fromkeys(p[0] for p in check.problems))
        messages = [p[2] for p in check.problems]
        self._staleness(state, timestamp, now, reasons, messages)
        t_band, h_band = ctl.bands(art, psi)
        temp = check.usable.get(t_band.reading) if t_band else None
        rh = check.usable.get(h_band.reading) if h_band else None
        t_v = t_band.violation(temp) if t_band else None
        h_v = h_band.violation(rh) if h_band else None
        self._handoff(state, t_band, h_band, temp, rh, t_v, h_v)
        if state.on_fallback:
            violating = (t_v or 0.0) > 0 or (h_v or 0.0) > 0
            reasons.append("sla_violation" if violating else "recovering")
            messages.append(
                f"the zone is outside its SLA band (temperature {t_v or 0:.2f} C, humidity {h_v or 0:.2f} "
                f"%RH); the fallback serves until it has been {s.handoff_return_steps} steps inside the band "
                f"by {s.handoff_return_margin_c:g} C ({state.in_band_steps} so far)"
                if violating
                else f"back in band {state.in_band_steps}/{s.handoff_return_steps} steps; the policy "
                "returns after the dwell"
            )
        share, newly = self._distrust(state, timestamp, any(r in SLA_REASONS for r in reasons))
        if state.distrusted:
            reasons.append("policy_distrusted")
            messages.append(
                f"the fallback served {share:.0%} of the last {s.distrust_window_s / 3600:g} h (more than "
                f"{s.distrust_share:.0%}): the zone stays on the fallback until an operator re-enables the "
                f"policy (POST /v1/zones/{zone_id}/policy-trust) or a new spec revision is activated"
            )
        if not has_policy:
            reasons.append("no_policy")
            messages.append(f"zone {zone_id!r} has no active spec; post one to /v1/zones/{zone_id}/specs")
        recent = self.recent(state, timestamp)
        # without a recent setpoint of its own, the layer starts from what the plant runs now (_plant_now:
        # the client's read-back, else the measured supply air and the safe side); a policy's first step is
        # rate limited from there too
        own = state.last_action if recent else None
        cold = own is None
        last = self._plant_now(ctl, check, readback) if own is None else own
        if reasons:
            state.coil_hold = False
            setpoints = self._fallback(state, ctl, check, psi, last)
            setpoints, overrides = clamp_and_limit(art, setpoints, None, None)
        else:
            state.law = None
            max_step = [s.rate_limit_fraction * (h - lo) for lo, h in zip(ctl.low, ctl.high, strict=True)]
            limited, overrides = clamp_and_limit(art, policy(), last, max_step)
            # the envelope needs a setpoint this process applied (a first reading's coil rise may be stale),
            # or, cold, the plant's own setpoints read back by the client for every action
            if not cold:
                refs = [last] + ([state.prev_action] if state.prev_action is not None else [])
            else:
                refs = [last] if readback and len(readback) == len(last) else []
            setpoints, more = self._envelope(state, art, ctl, check, t_band, limited, refs)
            overrides += more
        state.prev_action = state.last_action if recent else None
        state.last_action = setpoints
        if state.last_t is not None and timestamp - state.last_t > self._s.stale_after_s:
            state.jumped_from = state.last_t  # a jump ahead: a later run of agreeing steps may re-anchor
        state.last_t = timestamp if state.last_t is None else max(state.last_t, timestamp)
        return Decision(
            setpoints,
            "fallback" if reasons else "policy",
            reasons,
            messages,
            overrides,
            t_v,
            h_v,
            share,
            state.distrusted,
            newly,
            {
                "state": "fallback" if state.on_fallback else "policy",
                "in_band_steps": state.in_band_steps,
                "return_after_steps": s.handoff_return_steps,
            },
            (t_band, h_band),
        )

    # --- the parts --------------------------------------------------------------------------------------
    def _staleness(
        self, state: ZoneSafety, ts: float, now: float, reasons: list[str], messages: list[str]
    ) -> None:
        """``server`` clock: the age against the wall clock. ``zone`` clock: the age against the zone's
        newest timestamp; when one bad timestamp made the zone clock jump ahead, :data:`REANCHOR_STEPS`
        consecutive steps that agree with each other (in order, less than ``stale_after_s`` apart) and
        carry on from the clock before the jump re-anchor it instead of pinning the zone in fallback. Old
        readings behind a clock that advanced step by step (a gateway replaying a buffer) stay stale."""
        s = self._s
        why = None
        if s.staleness_clock == "server":
            age = now - ts
            if age > s.stale_after_s or -age > s.max_clock_skew_s:
                why = (
                    f"timestamp is {age:+.0f} s from the server clock (stale after {s.stale_after_s:g} s, "
                    f"future skew {s.max_clock_skew_s:g} s)"
                )
        elif state.last_t is None or state.last_t - ts <= s.stale_after_s:
            state.behind_t, state.behind_n = None, 0
        else:
            if state.behind_t is not None and 0 <= ts - state.behind_t <= s.stale_after_s:
                state.behind_n += 1
            else:
                state.behind_n = 1
            state.behind_t = ts
            # only a clock that jumped ahead re-anchors, and only to steps that carry on from where it was
            # before the jump: a gateway replaying old readings behind a clock that advanced step by step
            # stays stale for as long as it does so
            slipped = state.jumped_from is not None and ts >= state.jumped_from
            if slipped and state.behind_n >= REANCHOR_STEPS:
                state.last_t, state.behind_t, state.behind_n, state.jumped_from = ts, None, 0, None
            else:
                why = (
                    f"timestamp is {state.last_t - ts:.0f} s older than the zone's newest observation (stale "
                    f"after {s.stale_after_s:g} s; {REANCHOR_STEPS - state.behind_n} more consecutive steps "
                    "like this re-anchor the zone clock)"
                )
        if why is not None:
            reasons.append("stale")
            messages.append(why)

    def _handoff(
        self,
        state: ZoneSafety,
        t_band: Band | None,
        h_band: Band | None,
        temp: float | None,
        rh: float | None,
        t_v: float | None,
        h_v: float | None,
    ) -> None:
        """Enter past the margin outside the band on ``handoff_enter_steps`` consecutive steps (at once past
        the larger margin); return after the dwell inside the band with margin."""
        s = self._s
        if temp is None and rh is None:
            return  # nothing to judge by: the latch holds (a missing reading is its own reason)
        t, h = t_v or 0.0, h_v or 0.0
        if t > s.handoff_enter_margin_c or h > s.handoff_enter_margin_rh:
            state.outside_steps += 1
            now = t > s.handoff_enter_now_margin_c or h > s.handoff_enter_now_margin_rh
            if now or state.on_fallback or state.outside_steps >= s.handoff_enter_steps:
                state.on_fallback, state.in_band_steps = True, 0
            return
        state.outside_steps = 0
        if not state.on_fallback:
            return
        inside = (t_band is None or t_band.inside_by(temp, s.handoff_return_margin_c)) and (
            h_band is None or rh is None or h_band.inside_by(rh, s.handoff_return_margin_rh)
        )
        state.in_band_steps = state.in_band_steps + 1 if inside else 0
        if state.in_band_steps >= s.handoff_return_steps:
            state.on_fallback, state.in_band_steps = False, 0

    def _distrust(self, state: ZoneSafety, timestamp: float, sla_fallback: bool) -> tuple[float, bool]:
        """Share of the window's control steps the fallback served for the SLA; True when newly distrusted."""
        h = state.history
        h.append((timestamp, sla_fallback))
        state.history_fallbacks += sla_fallback
        while h and h[0][0] <= timestamp - self._s.distrust_window_s:
            state.history_fallbacks -= h.popleft()[1]
        share = state.history_fallbacks / self.window_steps
        if share > self._s.distrust_share and not state.distrusted:
            state.distrusted = True
            return share, True
        return share, False

    @staticmethod
    def _plant_now(
        ctl: Controls, check: ObservationCheck, readback: Mapping[int, float] | None = None
    ) -> np.ndarray:
        """What the plant runs now, when this layer has no recent setpoint of its own: the setpoints the
        client read back where it sent them, else the measured supply air for the supply setpoint and the
        safe side elsewhere. Without a read-back the safe side is a guess (full airflow on a plant that ran
        0.65 made the first step cool twice: the rate limit counted from 1.0, not from what the fans ran)."""
        lay, r = ctl.layout, ctl.roles
        now = lay.conservative.copy()
        sa = check.usable.get(r["supply_temperature"])
        if sa is not None:
            now[lay.supply] = min(max(sa, lay.low[lay.supply]), lay.high[lay.supply])  # sa is finite
        for j, v in (readback or {}).items():
            now[j] = min(max(v, lay.low[j]), lay.high[j])
        return now

    def _fallback(
        self,
        state: ZoneSafety,
        ctl: Controls,
        check: ObservationCheck,
        psi: Mapping[str, float],
        last: np.ndarray,
    ) -> np.ndarray:
        """The fallback law from the setpoints last applied (or, cold, the measured supply air)."""
        lay, r, obs = ctl.layout, ctl.roles, check.usable
        if state.law is None:
            state.law = FallbackState(last.copy())
        nan = float("nan")
        x = LawInputs(
            zone_temperature=np.float64(obs.get(r["zone_temperature"], nan)),
            temperature_setpoint=np.float64(psi.get(r["temperature_setpoint"], nan)),
            supply_temperature=np.float64(obs.get(r["supply_temperature"], nan)),
            utilisation=np.float64(obs.get(r["utilisation"], nan)),
            it_power=np.float64(obs.get(r["it_power"], nan)),
            zone_humidity=np.float64(obs[r["zone_humidity"]]) if r["zone_humidity"] in obs else None,
            humidity_setpoint=(
                np.float64(psi[r["humidity_setpoint"]]) if r["humidity_setpoint"] in psi else None
            ),
        )
        out, state.law = fallback_step(x, state.law, lay, self.tuning)
        return np.asarray(out, dtype=np.float64)

    def _envelope(
        self,
        state: ZoneSafety,
        art: Artefact,
        ctl: Controls,
        check: ObservationCheck,
        t_band: Band | None,
        proposed: np.ndarray,
        refs: list[np.ndarray],
    ) -> tuple[np.ndarray, list[dict[str, float | str]]]:
        """Keep the (clamped, rate-limited) policy setpoints out of moves predicted to take the zone past
        ``envelope_margin_c`` inside its band edges. When the zone already is past that margin, the move must
        be predicted to bring it ``envelope_return_fraction`` of the way back: counted from the last setpoints,
        which the next step's move starts from again, that is integral action on the excess, and the policy
        stays in charge where a proportional policy would settle at (or beyond) the band edge of a plant
        unlike its training plants.

        Prediction (energy balance with the measured coil rise ``dT = zone - supply air``): the zone moves
        one to one with the supply setpoint and ``dT`` scales with old / proposed airflow. The move is
        counted from each of ``refs`` (the last setpoints and the ones before: the zone reading may not show
        the last move yet -- equipment mass, a lagged sensor) and the stricter prediction holds. Only the
        supply setpoint is moved; the airflow is held at its last value when no supply setpoint could
        compensate.

        The prediction assumes the coil reaches the supply setpoint. Where it does not (measured supply air
        more than ``COIL_SHORT_C`` above the last setpoint: a chilled-water setpoint too warm for it, a weak
        coil) while the zone is past the hot margin, a colder supply setpoint cools nothing; then the coil's
        water setpoint (the ``coil_water_setpoint`` role: the chilled water; in a layout without it, every
        other actuator) steps towards its safe side from its last value at the fallback law's ramp
        (``FallbackTuning.ramp_fraction`` of its range per step), as the law would move it, or further
        where the policy asks. Once it has, it holds (no move away from the safe side) until the zone is
        back at its band centre. The tower fan is left to the policy: it sets the condenser water, which
        changes the chiller's power, not the water the coil gets (the chiller holds its setpoint).
        """
        lay, r, obs = ctl.layout, ctl.roles, check.usable
        temp, sa = obs.get(r["zone_temperature"]), obs.get(r["supply_temperature"])
        if t_band is None or temp is None or not refs:
            state.coil_hold = False
            return proposed, []
        # Python floats (2-element numpy arrays cost more per operation than the arithmetic)
        want, low, high = proposed.tolist(), ctl.low, ctl.high
        out, refs_f = list(want), [ref.tolist() for ref in refs]
        i, a, last = lay.supply, lay.airflow, refs_f[0]
        d_t = max(0.0, temp - (sa if sa is not None else last[i]))
        m, back = self._s.envelope_margin_c, self._s.envelope_return_fraction
        # past the margin already: the move must bring the zone `back` of the way to it (never demand more)
        cap = max(t_band.high - m, temp - back * (temp - (t_band.high - m)))
        floor = min(t_band.low + m, temp + back * (t_band.low + m - temp))

        def supply_range(f: float | None) -> tuple[float, float]:
            lo, hi = -math.inf, math.inf
            for ref in refs_f:
                ratio = 1.0 if a is None or f is None else max(ref[a], 1e-3) / max(f, 1e-3)
                shift = temp - ref[i] + d_t * (ratio - 1.0)  # predicted zone = supply setpoint + shift
                lo, hi = max(lo, floor - shift), min(hi, cap - shift)
            return lo, hi

        u_lo, u_hi = supply_range(None if a is None else out[a])
        short = bool(lay.others) and sa is not None and sa > last[i] + COIL_SHORT_C
        if a is not None and u_hi < low[i] + SUPPLY_HEADROOM_C:
            # the supply air (nearly) cannot hold the zone alone: no less airflow, and more when it cannot or
            # when the zone is already past the hot margin (a load step or a lagged reading would find no
            # supply left: on held-out z2-fans a zone held at minimum airflow with 12.5 C supply air rose
            # 0.7 C in one step and reached 1.26 C above its band); not for a short coil, whose supply
            # setpoint at the floor is not what it delivers: its water steps below (both levers at once,
            # from one noisy reading, took d's zone on z1-sensors 1.4 C down in a step); and no step of air
            # at all, even where the supply air cannot hold the zone, while the coil's water steps or is held
            # on its safe side (one lever at a time: d's 27 C zone on z1-sensors, short coil, supply setpoint
            # at its floor, read 27.94 C for a true 27.56, got +0.18 airflow with 1.2 K colder water in the
            # same step and fell to 25.16 C, 0.84 C below its band, in two steps)
            step = self._s.rate_limit_fraction * (high[a] - low[a])
            hot = temp > t_band.high - m and not short
            water = state.coil_hold or (short and temp > cap)  # the coil's water steps or is held (below)
            more = last[a] + step if (u_hi < low[i] or hot) and not water else last[a]
            out[a] = min(max(out[a], more), high[a])
            u_lo, u_hi = supply_range(out[a])
        out[i] = min(max(out[i], u_lo), u_hi)  # the hot side wins if the two cannot both hold
        # the coil is short: past the hot margin its water setpoint steps towards its safe side; once it
        # has, it holds (no move away from it) until the zone is back at its band centre (a policy undoing
        # the step as soon as the coil caught up made the zone cycle into a hand-off)
        centre = 0.5 * (t_band.low + t_band.high)
        state.coil_hold = bool((short and temp > cap) or (state.coil_hold and temp > centre))
        if state.coil_hold:
            cons = lay.conservative.tolist()
            for j in lay.others if lay.coil_water is None else (lay.coil_water,):
                toward = last[j]
                if short and temp > cap:
                    # one ramp step counted from each of refs (the reading may not show the last step yet,
                    # as with the supply setpoint): the smallest move holds, never away from the safe side
                    step = self.tuning.ramp_fraction * (high[j] - low[j])
                    moves = [ref[j] + min(max(cons[j] - ref[j], -step), step) for ref in refs_f]
                    least = max(moves, key=lambda v: abs(cons[j] - v))
                    if abs(cons[j] - least) < abs(cons[j] - toward):
                        toward = least
                if abs(cons[j] - toward) < abs(cons[j] - out[j]):
                    out[j] = toward
        out = [clip_float(v, lo, hi) for v, lo, hi in zip(out, low, high, strict=True)]
        overrides = [
            _ov(art, j, "envelope", want[j], out[j]) for j in range(len(out)) if abs(out[j] - want[j]) > 1e-9
        ]
        return np.array(out), overrides


def clamp_and_limit(
    art: Artefact,
    requested: np.ndarray | list[float],
    previous: np.ndarray | None,
    max_step: np.ndarray | list[float] | None,
) -> tuple[np.ndarray, list[dict[str, float | str]]]:
    """Clamp to actuator bounds, then limit the change from ``previous`` to ``max_step`` per action
    (in Python floats, with numpy's clip semantics: NaN propagates)."""
    overrides: list[dict[str, float | str]] = []
    req = requested.tolist() if isinstance(requested, np.ndarray) else list(requested)
    low, high = art.act_low.tolist(), art.act_high.tolist()
    out = [clip_float(v, lo, hi) for v, lo, hi in zip(req, low, high, strict=True)]
    for i, (r, o) in enumerate(zip(req, out, strict=True)):
        if o != r:
            overrides.append(_ov(art, i, "clamp", r, o))
    if previous is not None and max_step is not None:
        steps = max_step.tolist() if isinstance(max_step, np.ndarray) else max_step
        limited = [clip_float(o, p - m, p + m) for o, p, m in zip(out, previous.tolist(), steps, strict=True)]
        for i, (o, v) in enumerate(zip(out, limited, strict=True)):
            if abs(v - o) > 1e-9:
                overrides.append(_ov(art, i, "rate_limit", o, v))
        out = limited
    return np.array(out, dtype=np.float64), overrides


def _ov(art: Artefact, i: int, kind: str, requested: float, applied: float) -> dict[str, float | str]:
    return {
        "action": art.action_names[i],
        "kind": kind,
        "requested": float(requested),
        "applied": float(applied),
    }
