"""The fallback law's one-zone path: :func:`policy_artefact.fallback_law.fallback_step` on scalar
readings (the service's case) in Python floats, line for line the arithmetic of the array path (same
operations in the same order, so the same IEEE doubles; numpy's per-call overhead on 0-d values cost more
than the law itself). tests/policy_artefact/test_fallback_law_scalar.py checks the two agree bit for bit."""

from __future__ import annotations

import numpy as np

from policy_artefact.fallback_types import (
    ActionLayout,
    FallbackState,
    FallbackTuning,
    LawInputs,
    humidity_sla,
)
from policy_artefact.float_ops import INF as _INF
from policy_artefact.float_ops import NAN as _NAN
from policy_artefact.float_ops import as_float as _f
from policy_artefact.float_ops import clip_float
from policy_artefact.float_ops import finite as _fin
from policy_artefact.float_ops import ieee_div as _div
from policy_artefact.float_ops import np_max as _max
from policy_artefact.float_ops import np_min as _min
from policy_artefact.float_ops import towards as _towards_one
from policy_artefact.load_model import load_ratio, update_fit

# Line for line the arithmetic of :func:`fallback_step` (same operations in the same order, so the same
# IEEE doubles); numpy's NaN-propagating maximum/minimum/clip are those of :mod:`policy_artefact.float_ops`.
_SCALAR = (float, int, np.floating, np.integer)


def _scalars(x: LawInputs, state: FallbackState) -> bool:
    for v in (
        x.zone_temperature,
        x.temperature_setpoint,
        x.supply_temperature,
        x.utilisation,
        x.it_power,
        x.zone_humidity,
        x.humidity_setpoint,
        state.error,
        state.utilisation,
        state.humidity_error,
    ):
        if v is not None and not isinstance(v, _SCALAR) and not (isinstance(v, np.ndarray) and v.ndim == 0):
            return False
    return state.load_fit is None or np.ndim(state.load_fit) == 1


def _fallback_step_one(
    x: LawInputs, state: FallbackState, layout: ActionLayout, tuning: FallbackTuning, prev: list[float]
) -> tuple[np.ndarray, FallbackState]:
    low, high, cons = layout.low.tolist(), layout.high.tolist(), layout.conservative.tolist()
    out = list(prev)
    ramp = [tuning.ramp_fraction * (h - lo) for lo, h in zip(low, high, strict=True)]
    for i in layout.others:
        out[i] = _towards_one(prev[i], cons[i], ramp[i])
    temp = _f(x.zone_temperature)
    s = layout.supply
    u_prev = prev[s]
    sa = u_prev if x.supply_temperature is None else _f(x.supply_temperature)
    sa = sa if _fin(sa) else u_prev
    d_t = _max(temp - sa if _fin(temp) else 0.0, 0.0)
    ff = 0.0
    target = _f(x.temperature_setpoint) - tuning.target_offset_c
    fit = None if state.load_fit is None else np.asarray(state.load_fit, dtype=np.float64).tolist()
    rise: float | None = None
    if x.utilisation is not None and state.utilisation is not None:
        u_now, u_old = _f(x.utilisation), _f(state.utilisation)
        fit = update_fit(fit, u_old, None if x.it_power is None else _f(x.it_power), tuning.load_memory)
        ratio = load_ratio(fit, u_now, u_old, tuning.idle_share)
        rise = ratio - 1.0 if _fin(ratio) else 0.0
    if layout.airflow is not None:
        a = layout.airflow
        f_prev = _max(prev[a], 1e-3)
        room = tuning.airflow_headroom_c
        short = clip_float((room - (u_prev - low[s])) / room, 0.0, 1.0)
        lag = clip_float((sa - u_prev) / tuning.tracking_window_c, 0.0, 1.0)
        above = temp - target
        above = above if _fin(above) else _INF
        warm = clip_float((above - tuning.airflow_hot_c) / tuning.airflow_hot_width_c, 0.0, 1.0)
        need = _max(_max(short, lag), warm)
        if humidity_sla(layout, x):
            need = 1.0
        step_up = ramp[a]
        if rise is not None:
            load = clip_float(rise / tuning.airflow_load_rise, 0.0, 1.0)
            need = _max(need, load)
            step_up = ramp[a] + load * (high[a] - low[a])
        goal = tuning.airflow_floor + (cons[a] - tuning.airflow_floor) * need
        f_new = f_prev + clip_float(goal - f_prev, -ramp[a], step_up)
        budget = 0.5 * tuning.max_supply_step_c
        f_cap = _div(f_prev * d_t, _max(d_t - budget, 1e-9)) if d_t > budget else _INF
        f_new = _min(f_new, f_cap) if f_new > f_prev else f_new
        f_floor = f_prev * d_t / (d_t + budget)
        f_new = _max(f_new, f_floor) if f_new < f_prev else f_new
        out[a] = f_new
        excess = temp - target - tuning.cooling_fade_start_c if _fin(temp) else 0.0
        hot = clip_float(excess / tuning.cooling_fade_width_c, 0.0, 1.0)
        ff = ff + (1.0 - hot) * d_t * (1.0 - _div(f_prev, f_new))
    if rise is not None:
        ff = ff - tuning.load_feedforward * d_t * rise
    err = temp - target
    e_prev = err if state.error is None else _f(state.error)
    e_prev = e_prev if _fin(e_prev) else err
    move = -(tuning.gain * err + tuning.damping * (err - e_prev)) + ff
    move = move if _fin(err) else 0.0
    move = clip_float(move, -tuning.max_supply_step_c, tuning.max_supply_step_c)
    base = clip_float(u_prev, sa - tuning.tracking_window_c, sa + tuning.tracking_window_c)
    out[s] = clip_float(base + move, low[s], high[s])
    h_err: float | None = None
    if layout.humidity_unit is not None:
        h = layout.humidity_unit
        rh, rh_sp = x.zone_humidity, x.humidity_setpoint
        safe = _towards_one(prev[h], cons[h], ramp[h])
        if rh is not None and rh_sp is not None:
            h_err = _f(rh) - (_f(rh_sp) - tuning.humidity_target_offset_rh)
            he_prev = h_err if state.humidity_error is None else _f(state.humidity_error)
            he_prev = he_prev if _fin(he_prev) else h_err
            h_move = tuning.humidity_gain * h_err + tuning.humidity_damping * (h_err - he_prev)
            h_move = clip_float(h_move, -2 * ramp[h], 2 * ramp[h])
            want = clip_float(prev[h] + h_move, -1.0, 1.0)
            out[h] = want if _fin(want) else safe
        else:
            out[h] = safe
    out = [clip_float(v, lo, hi) for v, lo, hi in zip(out, low, high, strict=True)]
    arr = np.array(out, dtype=np.float64)
    new_state = FallbackState(
        arr,
        np.float64(err if _fin(err) else _NAN),  # type: ignore[arg-type]
        None if x.utilisation is None else np.float64(x.utilisation),  # type: ignore[arg-type]
        None if fit is None else np.array(fit, dtype=np.float64),
        None if h_err is None else np.float64(h_err if _fin(h_err) else _NAN),  # type: ignore[arg-type]
    )
    return arr, new_state
