"""A zone's KPIs over a time window, computed from its step records (BOPTEST-style reads).

Every record counts one nominal control step (`DCOPILOT_CONTROL_STEP_S`, 15 min): violation C·h is the
sum of the steps' temperature violation times the step length in hours, energy the sum of the metered
power times the step length. PUE and WUE use the steps that carry the meter and an IT power reading.
The numbers are exactly these sums over the records `GET /v1/zones/{id}/history` returns for the same
window (tested). The window is half-open, from <= t < to: a day from midnight to midnight counts its 96
steps, and tiled daily reports sum to the whole.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime
from typing import Any

from sqlalchemy.orm import Session

from service.actions import repository as repo
from service.actions.history import epoch_window
from service.db.models import ActionStep
from service.zones.service import live_zone

PAGE = 5000


def _iter_steps(session: Session, zone_id: str, lo: float | None, hi: float | None) -> Iterator[ActionStep]:
    after = None
    while True:
        rows = repo.steps(session, zone_id, lo, hi, after, PAGE)
        yield from rows
        if len(rows) < PAGE:
            return
        after = rows[-1].id


def _ratio(num: float, den: float) -> float | None:
    return num / den if den > 0 else None


def kpi(
    session: Session, zone_id: str, t_from: float | None, t_to: float | None, step_s: float
) -> dict[str, Any]:
    live_zone(session, zone_id)
    lo, hi = epoch_window(t_from, t_to)
    h = step_s / 3600.0
    n = fallback = known = out_of_band = 0
    t_ch = rh_h = 0.0
    it_kwh = hvac_kwh = water_l = it_kwh_hvac = it_kwh_water = 0.0
    hvac_steps = water_steps = 0
    first = last = None
    for s in _iter_steps(session, zone_id, lo, hi):
        step: ActionStep = s
        n += 1
        first = step.t if first is None else min(first, step.t)
        last = step.t if last is None else max(last, step.t)
        fallback += step.mode == "fallback"
        t_v, h_v = step.temperature_violation, step.humidity_violation
        if t_v is not None or h_v is not None:
            known += 1
            out_of_band += (t_v or 0.0) > 0 or (h_v or 0.0) > 0
        t_ch += (t_v or 0.0) * h
        rh_h += (h_v or 0.0) * h
        it = step.observation.get("it_power")
        it_e = it * h if isinstance(it, int | float) else None
        if it_e is not None:
            it_kwh += it_e
        meters = step.meters or {}
        if "hvac_power" in meters:
            hvac_steps += 1
            hvac_kwh += meters["hvac_power"] * h
            it_kwh_hvac += it_e or 0.0
        if "water" in meters:
            water_steps += 1
            water_l += meters["water"]
            it_kwh_water += it_e or 0.0
    pue = _ratio(it_kwh_hvac + hvac_kwh, it_kwh_hvac) if hvac_steps else None
    return {
        "zone_id": zone_id,
        "from": datetime.fromtimestamp(lo, UTC) if lo is not None else None,
        "to": datetime.fromtimestamp(hi, UTC) if hi is not None else None,
        "first_step": datetime.fromtimestamp(first, UTC) if first is not None else None,
        "last_step": datetime.fromtimestamp(last, UTC) if last is not None else None,
        "steps": n,
        "step_s": step_s,
        "temperature_violation_ch": t_ch,
        "humidity_violation_rh_h": rh_h,
        "out_of_band_share": _ratio(out_of_band, known),
        "fallback_share": _ratio(fallback, n),
        "it_energy_kwh": it_kwh,
        "hvac_energy_kwh": hvac_kwh if hvac_steps else None,
        "water_l": water_l if water_steps else None,
        "pue": pue,
        "wue_l_per_kwh": _ratio(water_l, it_kwh_water) if water_steps else None,
        "hvac_metered_steps": hvac_steps,
        "water_metered_steps": water_steps,
    }
