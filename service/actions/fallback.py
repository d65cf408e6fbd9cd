"""The conservative fallback controller used when the safety layer does not trust the policy.

PI on zone air temperature -> supply-air setpoint around the artefact's conservative value, tracking
``setpoint - offset`` (a margin below the SLA setpoint); airflow at its maximum; the dehumidifier
proportional on relative humidity when the zone has one; every other actuator at its conservative value.
Without a usable zone temperature the supply-air setpoint stays at its conservative value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policy_artefact import Artefact

SUPPLY = "supply_air_temperature_setpoint"
AIRFLOW = "airflow_fraction"
DEHUM = "dehumidifier_command"


@dataclass(frozen=True)
class FallbackGains:
    kp: float
    ki: float
    offset_c: float
    humidity_gain: float


def fallback_action(
    art: Artefact,
    obs: dict[str, float],
    psi: dict[str, float],
    integral: float,
    gains: FallbackGains,
) -> tuple[np.ndarray, float]:
    """Physical actions (manifest order) and the updated integral; ``obs`` holds only usable readings."""
    act = art.act_conservative.copy()
    names = art.action_names
    temp, sp = obs.get("zone_air_temperature"), psi.get("temperature_setpoint")
    if SUPPLY in names and temp is not None and sp is not None:
        i = names.index(SUPPLY)
        lo, hi, nominal = art.act_low[i], art.act_high[i], art.act_conservative[i]
        err = temp - (sp - gains.offset_c)
        integral = float(np.clip(integral + gains.ki * err, lo - nominal, hi - nominal))
        act[i] = np.clip(nominal - gains.kp * err - integral, lo, hi)
    if AIRFLOW in names:
        i = names.index(AIRFLOW)
        act[i] = art.act_high[i]
    rh, rh_sp = obs.get("zone_relative_humidity"), psi.get("humidity_setpoint")
    if DEHUM in names and rh is not None:
        i = names.index(DEHUM)
        target = rh_sp if rh_sp is not None else 55.0
        act[i] = np.clip(gains.humidity_gain * (rh - target), art.act_low[i], art.act_high[i])
    return act, integral
