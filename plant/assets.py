"""The plant's assets, one numba function each: racks (IT power, with inlet-driven leakage and server fans),
the CRAC fan and cooling coil (bypass/contact-factor coil with condensation below the apparatus dew point),
the humidity unit, the chiller (Carnot-fraction COP with part-load degradation), the chilled-water pump and
the cooling tower (e-NTU approach, air-side evaporation). `plant.physics` couples them.

IT power (`rack_it_power`, `server_inlet_power`): linear idle-to-peak electronics power, optionally rising
with the server inlet (= zone air) temperature by leakage, plus optional server fans whose speed ramps with
the inlet (power by the cube law, part of the metered IT power; airflow sets the equipment-to-air
conductance). With the defaults (no leakage, no fans) the kernel computes exactly what it did before.

Contained aisles (`rack_inlet_temperature`): the servers breathe the supply air plus a recirculated
fraction r of the zone (hot-aisle/return) air; r = 1, the default, is the open well-mixed room whose
servers breathe the zone air. The coil may have a sensible capacity limit (`coil_capacity_limit`, 0 = none),
which is how a scene's cooling is sized against its IT load.

Every function reads the scene's parameter vector `p` (layout: `plant.kernel_layout`). Units: temperatures
C, power kW, mass flow kg/s, humidity ratio kg/kg.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.kernel_layout import (
    P_ADP,
    P_CF_MAX,
    P_CH_CAP,
    P_CH_COND_APP,
    P_CH_ETA,
    P_CH_EVAP_APP,
    P_CH_MIN_LIFT,
    P_CH_PLC,
    P_CHWP_FLOW,
    P_CHWP_FMIN,
    P_CHWP_POWER,
    P_COIL_CAP,
    P_CWP_FLOW,
    P_DH_CF,
    P_DH_M,
    P_DH_POWER,
    P_DH_TEVAP,
    P_FAN,
    P_FMIN,
    P_HAS_DH,
    P_HUM_CAP,
    P_HUM_POWER,
    P_IDLE,
    P_IT_SENS,
    P_IT_TREF,
    P_K_MASS,
    P_M_CRAC,
    P_PEAK,
    P_RECIRC,
    P_SFAN_MIN,
    P_SFAN_POWER,
    P_SFAN_RAMP,
    P_SFAN_T0,
    P_TW_AIR,
    P_TW_COC,
    P_TW_DRIFT,
    P_TW_NAT,
    P_TW_NEXP,
    P_TW_NTU,
)
from plant.psychro import (
    CP_AIR,
    CP_VAP,
    CP_WATER,
    H_FG0,
    enthalpy,
    saturated_temperature_from_enthalpy,
    saturation_humidity_ratio,
)


@njit(cache=True)
def rack_it_power(p: np.ndarray, servers: float, util: float) -> float:
    """Electronics power (kW) of `servers` units at utilisation `util` at or below the reference inlet.

    Linear idle-to-peak model P = n (P_idle + (P_peak - P_idle) u); the idle floor P_idle / P_peak is a
    scene parameter (0-60 % across the variants, 50 % in the nominal scenes).
    """
    return servers * (p[P_IDLE] + (p[P_PEAK] - p[P_IDLE]) * util)


@njit(cache=True)
def server_inlet_power(
    p: np.ndarray, servers: float, p_base: float, t_in: float
) -> tuple[float, float, float]:
    """IT power at server inlet temperature `t_in` (C): (electronics kW, server-fan kW, fan speed 0-1).

    Electronics: p_base (1 + s max(0, t_in - T_ref)), s the leakage sensitivity in 1/K. Server fans: speed
    v = clip(v_min + ramp (t_in - T_0), v_min, 1), power n P_fan v^3 by the affinity laws; both are part of
    the metered IT power. The room is well mixed, so the servers breathe the room air: t_in is the zone air
    temperature. With s = 0 and P_fan = 0 (nominal scenes) this returns (p_base, 0, 0) exactly.
    """
    p_chip = p_base * (1.0 + p[P_IT_SENS] * max(0.0, t_in - p[P_IT_TREF]))
    if p[P_SFAN_POWER] <= 0.0:
        return p_chip, 0.0, 0.0
    v = min(1.0, max(p[P_SFAN_MIN], p[P_SFAN_MIN] + p[P_SFAN_RAMP] * (t_in - p[P_SFAN_T0])))
    return p_chip, servers * p[P_SFAN_POWER] * v * v * v, v


@njit(cache=True)
def rack_inlet_temperature(p: np.ndarray, t_supply: float, t_zone: float) -> float:
    """Server inlet (C) = supply + r (zone - supply), r the recirculation fraction; the zone air when r = 1."""
    r = p[P_RECIRC]
    if r >= 1.0:
        return t_zone
    return t_supply + r * (t_zone - t_supply)


@njit(cache=True)
def coil_capacity_limit(p: np.ndarray, t_sa: float, t_ret: float, m_sup: float, cp: float) -> float:
    """Supply air (C) no colder than a coil of sensible capacity Q_max (kW) delivers: t_ret - Q_max/(m c_p).

    Q_max = 0 is an unlimited coil (the nominal scenes): t_sa is returned unchanged.
    """
    cap = p[P_COIL_CAP]
    if cap <= 0.0 or m_sup <= 0.0:
        return t_sa
    return max(t_sa, t_ret - cap / (m_sup * cp))


@njit(cache=True)
def mass_air_conductance(p: np.ndarray, fan_speed: float) -> float:
    """Equipment-to-air conductance (kW/K): forced convection by the server fans, ~ (airflow)^0.8.

    The scene's value holds at full server-fan speed; without modelled fans it is the constant value.
    """
    if p[P_SFAN_POWER] <= 0.0:
        return p[P_K_MASS]
    return p[P_K_MASS] * fan_speed**0.8


@njit(cache=True)
def crac_fan(p: np.ndarray, flow_cmd: float) -> tuple[float, float]:
    """Airflow (kg/s) and fan power (kW) by the fan affinity laws (power ~ flow^3)."""
    f = min(1.0, max(p[P_FMIN], flow_cmd))
    return f * p[P_M_CRAC], p[P_FAN] * f * f * f


@njit(cache=True)
def crac_coil(
    p: np.ndarray, t_ret: float, w_ret: float, t_sa_set: float, t_chw: float, pres: float
) -> tuple[float, float, float, float]:
    """Supply-air temperature reached by the chilled-water coil and its moisture-removal coefficient.

    Bypass/contact-factor coil: leaving air = CF * ADP + (1 - CF) * entering, ADP = chilled water +
    approach. The valve modulates CF up to its maximum to reach the setpoint. Below the ADP dew point the
    coil condenses: W_supply = W_return - CF (W_return - W_sat(ADP)).
    Returns (t_supply, cooling_on, wet_cf, w_sat_adp).
    """
    t_adp = t_chw + p[P_ADP]
    if t_ret <= t_adp + 0.05:
        return t_ret, 0.0, 0.0, 0.0
    t_min = t_ret - p[P_CF_MAX] * (t_ret - t_adp)
    t_sa = max(t_sa_set, t_min)
    if t_sa >= t_ret:
        return t_ret, 0.0, 0.0, 0.0
    cf = (t_ret - t_sa) / (t_ret - t_adp)
    w_adp = saturation_humidity_ratio(t_adp, pres)
    wet = cf if w_ret > w_adp else 0.0
    return t_sa, 1.0, wet, w_adp


@njit(cache=True)
def humidity_unit(p: np.ndarray, cmd: float, w_room: float, pres: float) -> tuple[float, float, float, float]:
    """Dehumidifier (cmd > 0, DX coil at its evaporator temperature) or humidifier (cmd < 0, ultrasonic).

    Returns (removal coefficient g [kg/s] acting on (W - w_evap), w_evap, vapour added [kg/s], power [kW]).
    """
    if p[P_HAS_DH] < 0.5 or cmd == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if cmd > 0.0:
        c = min(1.0, cmd)
        w_evap = saturation_humidity_ratio(p[P_DH_TEVAP], pres)
        g = c * p[P_DH_M] * p[P_DH_CF] if w_room > w_evap else 0.0
        return g, w_evap, 0.0, c * p[P_DH_POWER]
    c = min(1.0, -cmd)
    return 0.0, 0.0, c * p[P_HUM_CAP], c * p[P_HUM_POWER]


@njit(cache=True)
def chiller_power(p: np.ndarray, q_evap: float, t_chw: float, t_cw_out: float) -> float:
    """Compressor power (kW): COP = eta * T_evap / (T_cond - T_evap), degraded at part load."""
    if q_evap <= 0.0:
        return 0.0
    t_evap = t_chw - p[P_CH_EVAP_APP] + 273.15
    t_cond = t_cw_out + p[P_CH_COND_APP] + 273.15
    lift = max(p[P_CH_MIN_LIFT], t_cond - t_evap)
    cop = p[P_CH_ETA] * t_evap / lift
    plr = min(1.5, q_evap / p[P_CH_CAP])
    cop *= plr / (p[P_CH_PLC] + (1.0 - p[P_CH_PLC]) * plr)
    return q_evap / max(cop, 0.5)


@njit(cache=True)
def chw_pump_power(p: np.ndarray, q_evap: float) -> float:
    """Variable-speed chilled-water pump: flow follows load at a 5 K design delta-T, power ~ flow^3."""
    frac = q_evap / (CP_WATER * 5.0 * p[P_CHWP_FLOW])
    frac = min(1.0, max(p[P_CHWP_FMIN], frac))
    return p[P_CHWP_POWER] * frac * frac * frac


@njit(cache=True)
def tower_effectiveness(p: np.ndarray, fan: float) -> float:
    """Water-side effectiveness 1 - exp(-NTU), NTU ~ (air flow fraction)^n; natural draft when fan is low."""
    fa = max(fan, p[P_TW_NAT])
    return 1.0 - math.exp(-p[P_TW_NTU] * fa ** p[P_TW_NEXP])


@njit(cache=True)
def tower_water(
    p: np.ndarray,
    fan: float,
    q_rej: float,
    t_db: float,
    w_out: float,
    pres: float,
    t_water: float,
    eps: float,
) -> tuple[float, float, float]:
    """Evaporation from the tower's air-side balance, plus drift and blowdown, kg/s.

    The air gains the rejected heat as enthalpy (h_out = h_in + Q / m_air). Its dry-bulb approaches the mean
    water temperature with the tower effectiveness (sensible share); the rest of the enthalpy gain is
    moisture. Air that would be supersaturated leaves saturated at h_out. So cool, dry air and more airflow
    take a larger sensible share (less water per kWh); hot air evaporates more than Q / h_fg.
    """
    if q_rej <= 0.0:
        return 0.0, 0.0, 0.0
    m_air = max(fan, p[P_TW_NAT]) * p[P_TW_AIR]
    h_in = enthalpy(t_db, w_out)
    h_out = h_in + q_rej / m_air
    t_lv = t_db + eps * (t_water - t_db)
    w_lv = (h_out - CP_AIR * t_lv) / (H_FG0 + CP_VAP * t_lv)
    if w_lv > saturation_humidity_ratio(t_lv, pres):
        t_lv = saturated_temperature_from_enthalpy(h_out, pres, t_water)
        w_lv = saturation_humidity_ratio(t_lv, pres)
    evap = m_air * max(0.0, w_lv - w_out)
    drift = p[P_TW_DRIFT] * p[P_CWP_FLOW]
    blowdown = evap / (p[P_TW_COC] - 1.0)
    return evap, drift, blowdown
