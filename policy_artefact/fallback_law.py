"""The fallback control law, written once for the service's safety layer and the emulator's offline path.

Velocity-form PI on the zone air temperature moving the supply-air setpoint, with feedforward of the
measured coil temperature rise (zone minus supply air) for airflow and IT-load changes; the airflow is
regulated (below); every other actuator ramps from its last applied value to its conservative (safe-side)
value. Why it is stable on
every plant variant without per-plant tuning is argued with numbers in docs/service.md ("Safety net").

- **Velocity form, bumpless.** Each step moves the supply setpoint *from the value last applied*
  (``FallbackState.supply``) by ``-(gain * e + damping * (e - e_prev))``; at hand-over ``e_prev`` is the
  current error, so the first move has no proportional kick. There is no integral state to wind up: the
  command is clamped to the actuator range and kept within ``tracking_window_c`` of the measured supply
  air (a coil that cannot reach the setpoint does not let the command run away).
- **Rate limits.** The supply setpoint moves at most ``max_supply_step_c`` per step, every other actuator
  at most ``ramp_fraction`` of its range: an SLA change walks the zone into the new band instead of
  slamming the coil to its extreme.
- **Feedforward from the measured temperature rise.** The zone runs ``dT = zone - supply`` above the
  supply air, and ``dT`` scales with heat-to-air over airflow (energy balance). When the airflow ramps up
  or the scheduled IT load changes, the supply setpoint moves by the predicted change of ``dT`` in the
  same step, so those changes do not reach the zone (and the airflow ramp is slowed so the compensation
  fits the supply rate limit). The compensation is full while the zone is at most ``cooling_fade_start_c``
  (1 C) above its target and fades out over the next ``cooling_fade_width_c`` (1 C): a zone further above
  keeps the airflow's extra cooling. It used to fade out from the target itself, so a zone handed off
  0.2 C past its band (1.45 C above the target) got the whole ramp's cooling on top of the PI's, and on the
  lagged-sensor plants that carried it through the band and out of the cold edge (``python -m plant
  handover``: 0.33 C below the band on ``z2-airflow-low-sensors``, 0.06 C now). The law needs no plant
  constants: ``dT`` is measured every step.
- **Airflow regulated, not parked at full** (except where the law holds a humidity band, family c: there
  the humidity unit's gains were set at full airflow). The fan settles at ``airflow_floor`` (0.5, the tuned PI's)
  while the supply loop has room, and rises towards its safe side by how much of it the zone needs, the
  most of: the supply command within ``airflow_headroom_c`` (2 C) of its cold bound, the coil behind its
  setpoint (measured supply air above the command, over the tracking window), the zone more than
  ``airflow_hot_c`` (0.5 C) above the target (fully 0.5 C further), and a scheduled IT-power rise (the
  load fit's prediction; a rise of ``airflow_load_rise``, 50 %, takes it to the safe side at once: the
  step load of a light room reaches the zone inside one control step). Down at ``ramp_fraction`` per step,
  each move's dT compensation kept within half the supply rate limit (bumpless). Parked at full airflow
  the law cost 24-135 % more HVAC energy than the tuned PI on the plant variants (3 days), now -23 to
  +3.6 % where that PI holds the band (docs/plant.md, "The fallback's energy").
- **Target.** ``setpoint - target_offset_c`` with an offset of -0.3: 0.3 C above the setpoint, 0.7 C
  inside the warm edge of a +-1 C band (the tuned PI runs 0.8 C above it; 0.25 C below, the old target,
  cost 1.5-3 % more energy).
- **Humidity unit, same form.** Where the family has a humidity SLA, the command (>0 dehumidify, <0
  humidify) moves from the value last applied by ``humidity_gain * e + humidity_damping * (e - e_prev)``,
  ``e = RH - (setpoint - humidity_target_offset_rh)``, at most twice ``ramp_fraction`` of its range per step,
  clamped to [-1, 1]; at hand-over ``e_prev = e``. The command the RH needs grows with the latent load
  (ventilation air, leakage, a colder room), so a proportional law (the one this replaces: 0.03 per %RH)
  sat ``needed command / gain`` above the setpoint, 5-8 %RH at a 50-52 %RH setpoint on the zone-2 plants;
  the integral action removes that offset, and the clamped applied command is its only state (no windup:
  a saturated command moves back in the first step the error changes sign). A full command lowers the
  zone's RH by ~3 %RH at 22 C but ~18 %RH at 27 C (z2-heavy-humid), so the gains are set by the warm room
  with a lagged, noisy sensor (z2-airflow-low-sensors): there a gain of 0.03 lets the RH swing 7.5 %RH in
  2 h, 0.015 4.8 %RH. No humidity reading or SLA: the unit ramps to its safe side.

Everything is numpy and works element-wise on scalars or arrays (one entry per scene), so the plant's
batched evaluation runs the same code as the service.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

# the contract's vocabulary lives in policy_artefact.roles; re-exported for the imports that name it here
from policy_artefact.fallback_one import _fallback_step_one, _scalars
from policy_artefact.fallback_types import (
    ActionLayout,
    FallbackState,
    FallbackTuning,
    LawInputs,
    humidity_sla,
)
from policy_artefact.float_ops import clip_float
from policy_artefact.roles import DEFAULT_ROLES, SAFE_SIDE, control_roles

__all__ = [
    "DEFAULT_ROLES",
    "SAFE_SIDE",
    "ActionLayout",
    "FallbackState",
    "FallbackTuning",
    "LawInputs",
    "clip_float",
    "cold_start",
    "control_roles",
    "fallback_step",
]


_DEFAULT = FallbackTuning()  # the law's own constants


def cold_start(
    layout: ActionLayout,
    supply_air: np.ndarray | float | None = None,
    readback: Mapping[int, float] | None = None,
    scenes: int | None = None,
) -> np.ndarray:
    """The setpoints the law starts from when it applied none itself (bumpless as far as the plant is
    known): ``readback`` (action index -> the setpoint the plant runs, as read back) where given, else the
    measured supply air for the supply setpoint and the safe side elsewhere, each clipped to its bounds.
    ``scenes``: a batch of that many rows (``supply_air`` one value per scene)."""
    start = layout.conservative.copy() if scenes is None else np.tile(layout.conservative, (scenes, 1))
    s, low, high = layout.supply, layout.low, layout.high
    if supply_air is not None:
        if np.ndim(supply_air) == 0:
            start[s] = clip_float(float(supply_air), float(low[s]), float(high[s]))
        else:
            start[..., s] = _clip(supply_air, low[s], high[s])
    for j, v in (readback or {}).items():
        start[..., j] = clip_float(float(v), float(low[j]), float(high[j]))
    return start


def fallback_step(
    x: LawInputs, state: FallbackState, layout: ActionLayout, tuning: FallbackTuning = _DEFAULT
) -> tuple[np.ndarray, FallbackState]:
    """One fallback step: (actions in layout order, the state for the next step).

    Without a usable zone temperature the supply setpoint holds its last value (and still ramps nothing
    else towards danger: every other actuator moves towards its conservative value).

    One zone with scalar readings (the service's case) runs :func:`_fallback_step_one`, the same
    arithmetic in Python floats (numpy's per-call overhead on 0-d values cost more than the law itself);
    tests/policy_artefact checks the two agree bit for bit.
    """
    prev = np.asarray(state.actions, dtype=np.float64)
    if prev.ndim == 1 and _scalars(x, state):
        return _fallback_step_one(x, state, layout, tuning, prev.tolist())
    out = prev.copy()
    span = layout.high - layout.low
    ramp = tuning.ramp_fraction * span
    # every actuator the law does not regulate: from the last applied value towards the safe side
    for i in layout.others:
        out[..., i] = _towards(prev[..., i], layout.conservative[i], ramp[i])
    # airflow: towards its conservative value, slowed so the dT compensation fits the supply rate limit
    temp = np.asarray(x.zone_temperature, dtype=np.float64)
    s = layout.supply
    u_prev = prev[..., s]
    sa = _finite_or(x.supply_temperature, u_prev)
    d_t = np.maximum(np.where(np.isfinite(temp), temp - sa, 0.0), 0.0)  # measured coil temperature rise
    ff = np.zeros_like(u_prev)
    target = np.asarray(x.temperature_setpoint, dtype=np.float64) - tuning.target_offset_c
    # the coming step's IT power over the last one's, minus one (None: no utilisation to predict it by)
    fit, rise = state.load_fit, None
    if x.utilisation is not None and state.utilisation is not None:
        u_now, u_old = np.asarray(x.utilisation, dtype=np.float64), np.asarray(state.utilisation)
        fit = _update_fit(fit, u_old, x.it_power, tuning.load_memory)
        ratio = _load_ratio(fit, u_now, u_old, tuning.idle_share)
        rise = np.where(np.isfinite(ratio), ratio - 1.0, 0.0)
    if layout.airflow is not None:
        a = layout.airflow
        f_prev = np.maximum(prev[..., a], 1e-3)
        # how much of the safe side's airflow the zone needs: the most of the three shortfalls
        room = tuning.airflow_headroom_c
        short = _clip((room - (u_prev - layout.low[s])) / room, 0.0, 1.0)
        lag = _clip((sa - u_prev) / tuning.tracking_window_c, 0.0, 1.0)
        above = temp - target
        above = np.where(np.isfinite(above), above, np.inf)  # no reading or setpoint: the safe side
        warm = _clip((above - tuning.airflow_hot_c) / tuning.airflow_hot_width_c, 0.0, 1.0)
        need = np.maximum(np.maximum(short, lag), warm)
        if humidity_sla(layout, x):  # the humidity unit's gains hold the RH band at the safe side's airflow
            need = np.ones_like(need)
        step_up = ramp[a]
        if rise is not None:  # a scheduled load rise: the airflow rises with it, at once
            load = _clip(rise / tuning.airflow_load_rise, 0.0, 1.0)
            need = np.maximum(need, load)
            step_up = ramp[a] + load * span[a]
        goal = tuning.airflow_floor + (layout.conservative[a] - tuning.airflow_floor) * need
        f_new = f_prev + _clip(goal - f_prev, -ramp[a], step_up)
        # dT after the change is dT * f_prev / f_new; keep that compensation within half the supply limit
        budget = 0.5 * tuning.max_supply_step_c
        with np.errstate(divide="ignore", invalid="ignore"):
            f_cap = np.where(d_t > budget, f_prev * d_t / np.maximum(d_t - budget, 1e-9), np.inf)
        f_new = np.where(f_new > f_prev, np.minimum(f_new, f_cap), f_new)
        f_floor = f_prev * d_t / (d_t + budget)  # a cut's colder compensation within the same budget
        f_new = np.where(f_new < f_prev, np.maximum(f_new, f_floor), f_new)
        out[..., a] = f_new
        # compensated in full up to cooling_fade_start_c above the target, then fading out (a hot zone keeps
        # the cooling)
        excess = np.where(np.isfinite(temp), temp - target - tuning.cooling_fade_start_c, 0.0)
        hot = _clip(excess / tuning.cooling_fade_width_c, 0.0, 1.0)
        ff += (1.0 - hot) * d_t * (1.0 - f_prev / f_new)
    if rise is not None:
        ff -= tuning.load_feedforward * d_t * rise
    # supply setpoint: velocity-form PI from the last applied value, plus the feedforward
    err = temp - target
    e_prev = err if state.error is None else np.where(np.isfinite(state.error), state.error, err)
    move = -(tuning.gain * err + tuning.damping * (err - e_prev)) + ff
    move = np.where(np.isfinite(err), move, 0.0)
    move = _clip(move, -tuning.max_supply_step_c, tuning.max_supply_step_c)
    base = _clip(u_prev, sa - tuning.tracking_window_c, sa + tuning.tracking_window_c)
    out[..., s] = _clip(base + move, layout.low[s], layout.high[s])
    # humidity unit: velocity-form PI from the last applied command (no integral state to wind up: the
    # command itself is clamped), rate limited; no humidity reading or SLA -> towards the safe side
    h_err: np.ndarray | None = None
    if layout.humidity_unit is not None:
        h = layout.humidity_unit
        rh, rh_sp = x.zone_humidity, x.humidity_setpoint
        safe = _towards(prev[..., h], layout.conservative[h], ramp[h])
        if rh is not None and rh_sp is not None:
            h_err = np.asarray(rh, dtype=np.float64) - (
                np.asarray(rh_sp, dtype=np.float64) - tuning.humidity_target_offset_rh
            )
            he = state.humidity_error
            he_prev = h_err if he is None else np.where(np.isfinite(he), he, h_err)
            h_move = tuning.humidity_gain * h_err + tuning.humidity_damping * (h_err - he_prev)
            h_move = _clip(h_move, -2 * ramp[h], 2 * ramp[h])
            want = _clip(prev[..., h] + h_move, -1.0, 1.0)
            out[..., h] = np.where(np.isfinite(want), want, safe)
        else:
            out[..., h] = safe
    out = _clip(out, layout.low, layout.high)
    new_state = FallbackState(
        out,
        np.where(np.isfinite(err), err, np.nan),
        None if x.utilisation is None else np.asarray(x.utilisation, dtype=np.float64),
        fit,
        None if h_err is None else np.where(np.isfinite(h_err), h_err, np.nan),
    )
    return out, new_state


def _update_fit(
    fit: np.ndarray | None, u: np.ndarray, power: np.ndarray | float | None, memory: float
) -> np.ndarray | None:
    """Discounted least-squares sums of IT power against the utilisation that scheduled it."""
    if power is None:
        return fit
    p = np.asarray(power, dtype=np.float64)
    ok = np.isfinite(p) & np.isfinite(u)
    row = np.empty((*np.broadcast_shapes(p.shape, u.shape), 5))  # [1, u, P, uu, uP]
    row[..., 0], row[..., 1], row[..., 2], row[..., 3], row[..., 4] = 1.0, u, p, u * u, u * p
    fit = np.zeros_like(row) if fit is None else fit
    return np.where(ok[..., None], memory * fit + np.where(ok[..., None], row, 0.0), fit)


def _load_ratio(
    fit: np.ndarray | None, u_now: np.ndarray, u_old: np.ndarray, idle_share: float
) -> np.ndarray:
    """Predicted IT power of the coming step over the last one: from the fitted line P = a + b u where the
    utilisation has varied enough, else from the assumed idle share."""
    phi = idle_share
    prior = (phi + (1 - phi) * u_now) / np.maximum(phi + (1 - phi) * u_old, 1e-6)
    if fit is None:
        return prior
    n, su, sp, suu, sup = (fit[..., i] for i in range(5))
    with np.errstate(divide="ignore", invalid="ignore"):
        mu, mp = su / n, sp / n
        var = suu / n - mu * mu
        b = (sup / n - mu * mp) / var
        a = mp - b * mu
        fitted = (a + b * u_now) / (a + b * u_old)
    good = (n > 8) & (var > 4e-4) & np.isfinite(fitted) & (a + b * u_old > 0)
    return np.where(good, _clip(fitted, 0.5, 2.0), prior)


def _clip(x: Any, lo: Any, hi: Any) -> np.ndarray:
    """``np.clip`` (NaN propagates) without its Python-level wrapper: the service calls the law on
    scalars, where the wrapper cost more than the arithmetic."""
    return np.minimum(np.maximum(x, lo), hi)


def _towards(x: np.ndarray, goal: float, step: float) -> np.ndarray:
    return x + _clip(goal - x, -step, step)


def _finite_or(x: np.ndarray | float | None, default: np.ndarray) -> np.ndarray:
    if x is None:
        return default
    x = np.asarray(x, dtype=np.float64)
    return np.where(np.isfinite(x), x, default)
