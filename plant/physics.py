"""First-principles asset models and their coupling, compiled with numba and vectorised over scenes.

Assets (one numba function each): the two-node room, racks (IT power), the CRAC fan and cooling coil
(bypass/contact-factor coil with condensation below the apparatus dew point), the humidity unit, the chiller
(Carnot-fraction COP with part-load degradation), pumps and the cooling tower (e-NTU approach, air-side
evaporation). `air_loop_substep` (AirLoopManager) couples room air heat and moisture, `plant_loop_substep`
(PlantLoopManager) the chilled and condenser water, and `dc_step` (DCManager kernel) advances a batch of
scenes through one 15-minute control step in `n_sub` sub-steps.

IT power (`rack_it_power`, `server_inlet_power`): linear idle-to-peak electronics power, optionally rising
with the server inlet (= zone air) temperature by leakage, plus optional server fans whose speed ramps with
the inlet (power by the cube law, part of the metered IT power; airflow sets the equipment-to-air
conductance). With the defaults (no leakage, no fans) the kernel computes exactly what it did before.

Integration: the room air node is stiff (time constant ~100 s), so each sub-step solves the linear two-node
heat balance and the linear moisture balance *exactly* (matrix exponential of the 2x2 system, scalar
exponential for moisture) with the nonlinear couplings (coil limits, condensation, COP) frozen at the
sub-step start. Time integrals of the states are also exact, so the energy balance closes.

Units: temperatures C, power kW, heat capacity kJ/K, mass flow kg/s, time s, humidity ratio kg/kg.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from plant.psychro import (
    CP_AIR,
    CP_VAP,
    CP_WATER,
    H_FG,
    enthalpy,
    relative_humidity,
    saturated_temperature_from_enthalpy,
    saturation_humidity_ratio,
)

if TYPE_CHECKING:
    from plant.scene import Scene

# --- parameter vector layout ------------------------------------------------------------------------------
P_C_AIR = 0  # kJ/K, room air node heat capacity
P_M_AIR = 1  # kg, room dry-air mass (moisture node)
P_C_MASS = 2  # kJ/K, equipment/structure node
P_K_MASS = 3  # kW/K, mass <-> air conductance
P_F_AIR = 4  # 1, fraction of IT heat straight into air
P_UA = 5  # kW/K, envelope
P_M_OA = 6  # kg/s, outdoor air (infiltration/ventilation)
P_IDLE = 7  # kW per server
P_PEAK = 8  # kW per server
P_M_CRAC = 9  # kg/s, design airflow
P_FAN = 10  # kW at design airflow
P_FMIN = 11  # 1
P_CF_MAX = 12  # 1
P_ADP = 13  # K
P_HAS_DH = 14  # 0/1
P_DH_M = 15  # kg/s
P_DH_CF = 16
P_DH_TEVAP = 17  # C
P_DH_POWER = 18  # kW
P_HUM_CAP = 19  # kg/s
P_HUM_POWER = 20  # kW
P_CHW_RESET = 21  # K
P_CH_CAP = 22  # kW
P_CH_ETA = 23
P_CH_EVAP_APP = 24  # K
P_CH_COND_APP = 25  # K
P_CH_PLC = 26
P_CH_MIN_LIFT = 27  # K
P_CHW_MIN = 28  # C
P_CHW_MAX = 29  # C
P_CHWP_FLOW = 30  # kg/s
P_CHWP_POWER = 31  # kW
P_CHWP_FMIN = 32
P_CWP_FLOW = 33  # kg/s
P_CWP_POWER = 34  # kW
P_TW_AIR = 35  # kg/s
P_TW_FAN = 36  # kW
P_TW_NTU = 37
P_TW_NEXP = 38
P_TW_NAT = 39
P_TW_DRIFT = 40
P_TW_COC = 41
P_TW_DEFAULT = 42
# IT power model beyond the linear idle-to-peak curve (0 = off, the nominal scenes)
P_IT_SENS = 43  # 1/K, server power rise per K of server inlet above the reference (leakage)
P_IT_TREF = 44  # C, inlet temperature above which leakage power rises
P_SFAN_POWER = 45  # kW per server, server fans at full speed (0 = fans not modelled)
P_SFAN_MIN = 46  # 1, server fan minimum speed
P_SFAN_T0 = 47  # C, inlet temperature where the fans leave their minimum speed
P_SFAN_RAMP = 48  # 1/K, fan speed increase per K of inlet above P_SFAN_T0
N_PARAMS = 49

# --- state layout -----------------------------------------------------------------------------------------
S_TA = 0  # room air temperature
S_TM = 1  # equipment/structure temperature
S_W = 2  # room humidity ratio
S_TCW = 3  # condenser water leaving tower (warm start of the plant loop)
N_STATE = 4

# --- action layout (physical) -----------------------------------------------------------------------------
A_TSA = 0
A_FLOW = 1
A_DH = 2
A_CHW = 3
A_TOWER = 4
N_ACT = 5

# --- per-step outputs -------------------------------------------------------------------------------------
OUT_NAMES = (
    "zone_air_temperature",
    "zone_relative_humidity",
    "supply_air_temperature",
    "it_power",
    "crac_fan_power",
    "chiller_power",
    "chw_pump_power",
    "cw_pump_power",
    "tower_fan_power",
    "dehumidifier_power",
    "coil_load",
    "heat_rejected",
    "chilled_water_temperature",
    "condenser_water_temperature",
    "evaporation",
    "drift",
    "blowdown",
    "it_energy",
    # room energy-balance terms over the step (kJ): stored heat change and net inflow
    "room_stored_heat",
    "room_heat_in",
    "supply_heat_removed",
    "envelope_heat_in",
    "outdoor_dry_bulb",
    "outdoor_wet_bulb",
    "outdoor_relative_humidity",
    "mass_temperature",
    "server_fan_power",  # the server fans' share of it_power
)
OUT = {n: i for i, n in enumerate(OUT_NAMES)}
N_OUT = len(OUT_NAMES)
# index constants for the kernel (numba reads module-level ints as compile-time constants)
O_TA = OUT["zone_air_temperature"]
O_RH = OUT["zone_relative_humidity"]
O_TSA = OUT["supply_air_temperature"]
O_IT = OUT["it_power"]
O_FAN = OUT["crac_fan_power"]
O_CH = OUT["chiller_power"]
O_CHWP = OUT["chw_pump_power"]
O_CWP = OUT["cw_pump_power"]
O_TF = OUT["tower_fan_power"]
O_DH = OUT["dehumidifier_power"]
O_COIL = OUT["coil_load"]
O_REJ = OUT["heat_rejected"]
O_TCHW = OUT["chilled_water_temperature"]
O_TCW = OUT["condenser_water_temperature"]
O_EVAP = OUT["evaporation"]
O_DRIFT = OUT["drift"]
O_BLOW = OUT["blowdown"]
O_IT_E = OUT["it_energy"]
O_STORED = OUT["room_stored_heat"]
O_HEAT_IN = OUT["room_heat_in"]
O_SUP_REM = OUT["supply_heat_removed"]
O_ENV_IN = OUT["envelope_heat_in"]
O_DB = OUT["outdoor_dry_bulb"]
O_WB = OUT["outdoor_wet_bulb"]
O_ORH = OUT["outdoor_relative_humidity"]
O_TM = OUT["mass_temperature"]
O_SFAN = OUT["server_fan_power"]


def params_from_scene(scene: Scene) -> np.ndarray:
    """Flatten a validated Scene into the kernel parameter vector."""
    r, k, a, pl, ch, cp, cw, tw = (
        scene.room,
        scene.rack,
        scene.acu,
        scene.plant,
        scene.chiller,
        scene.chw_pump,
        scene.cw_pump,
        scene.tower,
    )
    p = np.zeros(N_PARAMS)
    rho = 1.18  # kg/m3 of room air
    p[P_C_AIR] = r["air_volume"] * rho * CP_AIR * r["air_capacity_multiplier"]
    p[P_M_AIR] = r["air_volume"] * rho
    p[P_C_MASS] = r["mass_heat_capacity"] * 1000.0
    p[P_K_MASS] = r["mass_air_conductance"]
    p[P_F_AIR] = r["it_heat_to_air_fraction"]
    p[P_UA] = r["envelope_ua"]
    p[P_M_OA] = r["outdoor_air_flow"]
    p[P_IDLE] = k["server_idle_power"]
    p[P_PEAK] = k["server_peak_power"]
    p[P_IT_SENS] = k["inlet_sensitivity"]
    p[P_IT_TREF] = k["inlet_reference_temperature"]
    p[P_SFAN_POWER] = k["fan_power"]
    p[P_SFAN_MIN] = k["fan_min_speed"]
    p[P_SFAN_T0] = k["fan_ramp_start"]
    p[P_SFAN_RAMP] = k["fan_ramp"]
    p[P_M_CRAC] = a["design_airflow"]
    p[P_FAN] = a["design_fan_power"]
    p[P_FMIN] = a["min_airflow_fraction"]
    p[P_CF_MAX] = a["coil_max_contact_factor"]
    p[P_ADP] = a["coil_adp_approach"]
    d = scene.dehumidifier
    if d is not None:
        p[P_HAS_DH] = 1.0
        p[P_DH_M] = d["airflow"]
        p[P_DH_CF] = d["contact_factor"]
        p[P_DH_TEVAP] = d["evaporator_temperature"]
        p[P_DH_POWER] = d["rated_power"]
        p[P_HUM_CAP] = d["humidifier_capacity"] / 3600.0
        p[P_HUM_POWER] = d["humidifier_power"]
    p[P_CHW_RESET] = pl["chilled_water_reset_offset"]
    p[P_CH_CAP] = ch["capacity"]
    p[P_CH_ETA] = ch["carnot_efficiency"]
    p[P_CH_EVAP_APP] = ch["evaporator_approach"]
    p[P_CH_COND_APP] = ch["condenser_approach"]
    p[P_CH_PLC] = ch["part_load_coefficient"]
    p[P_CH_MIN_LIFT] = ch["min_lift"]
    p[P_CHW_MIN] = ch["chilled_water_min"]
    p[P_CHW_MAX] = ch["chilled_water_max"]
    p[P_CHWP_FLOW] = cp["design_flow"]
    p[P_CHWP_POWER] = cp["design_power"]
    p[P_CHWP_FMIN] = cp["min_flow_fraction"]
    p[P_CWP_FLOW] = cw["design_flow"]
    p[P_CWP_POWER] = cw["design_power"]
    p[P_TW_AIR] = tw["design_airflow"]
    p[P_TW_FAN] = tw["design_fan_power"]
    p[P_TW_NTU] = tw["ntu_design"]
    p[P_TW_NEXP] = tw["ntu_airflow_exponent"]
    p[P_TW_NAT] = tw["natural_draft_fraction"]
    p[P_TW_DRIFT] = tw["drift_fraction"]
    p[P_TW_COC] = tw["cycles_of_concentration"]
    p[P_TW_DEFAULT] = tw["default_fan_speed"]
    return p


# === assets ===============================================================================================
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
    w_lv = (h_out - CP_AIR * t_lv) / (2501.0 + CP_VAP * t_lv)
    if w_lv > saturation_humidity_ratio(t_lv, pres):
        t_lv = saturated_temperature_from_enthalpy(h_out, pres, t_water)
        w_lv = saturation_humidity_ratio(t_lv, pres)
    evap = m_air * max(0.0, w_lv - w_out)
    drift = p[P_TW_DRIFT] * p[P_CWP_FLOW]
    blowdown = evap / (p[P_TW_COC] - 1.0)
    return evap, drift, blowdown


# === managers =============================================================================================
@njit(cache=True)
def plant_loop_substep(
    p: np.ndarray, q_evap: float, t_chw: float, t_wb: float, fan: float, t_cw_prev: float
) -> tuple[float, float, float, float]:
    """PlantLoopManager: chiller + condenser loop + tower in quasi-steady state (fixed-point on T_cw).

    Returns (chiller power, heat rejected, condenser water leaving tower, condenser water to tower).
    """
    eps = tower_effectiveness(p, fan)
    m_cw = p[P_CWP_FLOW]
    t_cold = t_cw_prev
    p_ch = 0.0
    q_rej = q_evap
    rng = 0.0
    for _ in range(4):
        rng = q_rej / (m_cw * CP_WATER)
        p_ch = chiller_power(p, q_evap, t_chw, t_cold + rng)
        q_rej = q_evap + p_ch
        rng = q_rej / (m_cw * CP_WATER)
        t_cold = t_wb + rng * (1.0 - eps) / eps
    return p_ch, q_rej, t_cold, t_cold + rng


@njit(cache=True)
def _expm2(a11: float, a12: float, a21: float, a22: float, h: float) -> tuple[float, float, float, float]:
    """exp(A h) of a 2x2 matrix with real distinct eigenvalues (Sylvester's formula)."""
    tr = a11 + a22
    det = a11 * a22 - a12 * a21
    disc = max(tr * tr * 0.25 - det, 0.0)
    s = math.sqrt(disc)
    l1 = tr * 0.5 + s
    l2 = tr * 0.5 - s
    if s < 1e-12:
        e = math.exp(l1 * h)
        return e * (1.0 + (a11 - l1) * h), e * a12 * h, e * a21 * h, e * (1.0 + (a22 - l1) * h)
    e1 = math.exp(l1 * h)
    e2 = math.exp(l2 * h)
    c = 1.0 / (l1 - l2)
    return (
        c * (e1 * (a11 - l2) - e2 * (a11 - l1)),
        c * (e1 - e2) * a12,
        c * (e1 - e2) * a21,
        c * (e1 * (a22 - l2) - e2 * (a22 - l1)),
    )


@njit(cache=True)
def air_loop_substep(
    p: np.ndarray,
    ta: float,
    tm: float,
    w: float,
    t_sa: float,
    g_sup: float,
    coil_wet: float,
    m_sup: float,
    w_adp: float,
    g_dh: float,
    w_dh: float,
    vapour_add: float,
    p_dh: float,
    p_it: float,
    p_sfan: float,
    k: float,
    p_fan: float,
    t_out: float,
    w_out: float,
    h: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """AirLoopManager: exact solution of the room's linear moisture and two-node heat balances over h.

    p_it is the servers' electronics heat (split between air and equipment node), p_sfan the server fans'
    heat (straight into the air stream), k the equipment-to-air conductance.

    Returns (ta, tm, w, mean ta, mean w, coil condensate kg/s, dehumidifier condensate kg/s,
    heat added by the humidity unit kW, envelope conductance kW/K).
    """
    m_air = p[P_M_AIR]
    m_oa = p[P_M_OA]
    # moisture: M dW/dt = -m CF (W - W_adp) + m_oa (W_out - W) - g_dh (W - W_dh) + vapour_add
    a = m_sup * coil_wet + m_oa + g_dh
    b = m_sup * coil_wet * w_adp + m_oa * w_out + g_dh * w_dh + vapour_add
    w_star = b / a
    lam = a / m_air
    ew = math.exp(-lam * h)
    w1 = w_star + (w - w_star) * ew
    w_mean = w_star + (w - w_star) * (1.0 - ew) / (lam * h)
    cond_coil = max(0.0, m_sup * coil_wet * (w_mean - w_adp))
    cond_dh = max(0.0, g_dh * (w_mean - w_dh))
    # humidity unit: its electric power and released latent heat warm the room; humidifying cools it.
    q_dh = p_dh + cond_dh * H_FG - vapour_add * H_FG
    # heat: two linear nodes
    cp = CP_AIR + CP_VAP * w
    g_env = p[P_UA] + m_oa * cp
    ca = p[P_C_AIR]
    cm = p[P_C_MASS]
    a11 = -(k + g_sup + g_env) / ca
    a12 = k / ca
    a21 = k / cm
    a22 = -k / cm
    b1 = (g_sup * t_sa + g_env * t_out + p_fan + q_dh + p[P_F_AIR] * p_it + p_sfan) / ca
    b2 = (1.0 - p[P_F_AIR]) * p_it / cm
    det = a11 * a22 - a12 * a21
    # x* = -A^-1 b
    xs1 = -(a22 * b1 - a12 * b2) / det
    xs2 = -(-a21 * b1 + a11 * b2) / det
    e11, e12, e21, e22 = _expm2(a11, a12, a21, a22, h)
    d1 = ta - xs1
    d2 = tm - xs2
    ta1 = xs1 + e11 * d1 + e12 * d2
    tm1 = xs2 + e21 * d1 + e22 * d2
    # integral of x over h: x* h + A^-1 (E - I) (x0 - x*)
    y1 = (e11 - 1.0) * d1 + e12 * d2
    y2 = e21 * d1 + (e22 - 1.0) * d2
    ta_mean = xs1 + (a22 * y1 - a12 * y2) / det / h
    return ta1, tm1, w1, ta_mean, w_mean, cond_coil, cond_dh, q_dh, g_env


@njit(cache=True)
def _weather_at(wx: np.ndarray, minute: float) -> tuple[float, float, float, float]:
    """Linear interpolation of the hourly table [db, w, p, wb] at a minute of the (wrapping) year."""
    hours = minute / 60.0
    i0 = int(hours)  # minute >= 0, so this floors
    f = hours - i0
    n = wx.shape[0]
    i0 = i0 % n
    i1 = (i0 + 1) % n
    return (
        wx[i0, 0] + f * (wx[i1, 0] - wx[i0, 0]),
        wx[i0, 1] + f * (wx[i1, 1] - wx[i0, 1]),
        wx[i0, 2] + f * (wx[i1, 2] - wx[i0, 2]),
        wx[i0, 3] + f * (wx[i1, 3] - wx[i0, 3]),
    )


@njit(cache=True)
def dc_step(
    p: np.ndarray,
    state: np.ndarray,
    act: np.ndarray,
    servers: np.ndarray,
    util: np.ndarray,
    minute: np.ndarray,
    wx: np.ndarray,
    plant_mode: int,
    n_sub: int,
    dt_step: float,
    out: np.ndarray,
) -> None:
    """DCManager kernel: advance every scene of the batch by one control step of `dt_step` seconds.

    plant_mode 0: chilled water follows the supply-air setpoint (reset) and the tower fan runs at its
    default speed; plant_mode 1: chilled-water setpoint and tower fan are actions.
    """
    h = dt_step / n_sub
    nb = state.shape[0]
    inlet_model = p[P_IT_SENS] > 0.0 or p[P_SFAN_POWER] > 0.0
    for i in range(nb):
        ta = state[i, S_TA]
        tm = state[i, S_TM]
        w = state[i, S_W]
        t_cw = state[i, S_TCW]
        t_sa_set = act[i, A_TSA]
        m_sup, p_fan = crac_fan(p, act[i, A_FLOW])
        if plant_mode == 0:
            t_chw = min(p[P_CHW_MAX], max(p[P_CHW_MIN], t_sa_set - p[P_CHW_RESET]))
            tower_fan = p[P_TW_DEFAULT]
        else:
            t_chw = min(p[P_CHW_MAX], max(p[P_CHW_MIN], act[i, A_CHW]))
            tower_fan = min(1.0, max(0.0, act[i, A_TOWER]))
        p_base = rack_it_power(p, servers[i], util[i])
        p_tf = p[P_TW_FAN] * tower_fan * tower_fan * tower_fan
        e_fan = e_ch = e_chwp = e_tf = e_dh = e_it = e_sfan = q_coil_sum = q_rej_sum = 0.0
        tsa_sum = tcw_sum = evap = drift = blow = 0.0
        stored0 = p[P_C_AIR] * ta + p[P_C_MASS] * tm
        heat_in = sup_removed = env_in = 0.0
        t_db = t_wb = pres = w_out = 0.0
        for k in range(n_sub):
            t_db, w_out, pres, t_wb = _weather_at(wx, minute[i] + (k + 0.5) * h / 60.0)
            t_sa, cool_on, coil_wet, w_adp = crac_coil(p, ta, w, t_sa_set, t_chw, pres)
            g_dh, w_dh, vapour, p_dh = humidity_unit(p, act[i, A_DH], w, pres)
            # servers breathe the room air: inlet-dependent power frozen at the sub-step start
            if inlet_model:
                p_chip, p_sfan, v_sfan = server_inlet_power(p, servers[i], p_base, ta)
                k_mass = mass_air_conductance(p, v_sfan)
            else:
                p_chip, p_sfan, k_mass = p_base, 0.0, p[P_K_MASS]
            p_it = p_chip + p_sfan
            cp = CP_AIR + CP_VAP * w
            g_sup = cool_on * m_sup * cp
            ta, tm, w, ta_mean, w_mean, cond_coil, _cond_dh, q_dh, g_env = air_loop_substep(
                p, ta, tm, w, t_sa, g_sup, coil_wet, m_sup * cool_on, w_adp, g_dh, w_dh, vapour, p_dh, p_chip,
                p_sfan, k_mass, p_fan, t_db, w_out, h,
            )  # fmt: skip
            # coil load from the air-side enthalpy change (supply leaves at t_sa with the condensate removed)
            if cool_on > 0.0:
                w_sa = w_mean - (cond_coil / m_sup)
                q_coil = m_sup * (enthalpy(ta_mean, w_mean) - enthalpy(t_sa, w_sa))
            else:
                q_coil = 0.0
            q_coil = max(q_coil, 0.0)
            p_ch, q_rej, t_cw, t_hot = plant_loop_substep(p, q_coil, t_chw, t_wb, tower_fan, t_cw)
            eps = tower_effectiveness(p, tower_fan)
            ev, dr, bd = tower_water(p, tower_fan, q_rej, t_db, w_out, pres, 0.5 * (t_cw + t_hot), eps)
            p_chwp = chw_pump_power(p, q_coil)
            # accumulate (kJ or kg over the sub-step)
            e_fan += p_fan * h
            e_ch += p_ch * h
            e_chwp += p_chwp * h
            e_tf += p_tf * h
            e_dh += p_dh * h
            e_it += p_it * h
            e_sfan += p_sfan * h
            q_coil_sum += q_coil * h
            q_rej_sum += q_rej * h
            tsa_sum += t_sa * h
            tcw_sum += t_cw * h
            evap += ev * h
            drift += dr * h
            blow += bd * h
            heat_in += (p_it + p_fan + q_dh) * h
            sup_removed += g_sup * (ta_mean - t_sa) * h
            env_in += g_env * (t_db - ta_mean) * h
        state[i, S_TA] = ta
        state[i, S_TM] = tm
        state[i, S_W] = w
        state[i, S_TCW] = t_cw
        T = dt_step
        out[i, O_TA] = ta
        out[i, O_RH] = 100.0 * relative_humidity(ta, w, pres)
        out[i, O_TSA] = tsa_sum / T
        out[i, O_IT] = e_it / T
        out[i, O_FAN] = e_fan / T
        out[i, O_CH] = e_ch / T
        out[i, O_CHWP] = e_chwp / T
        out[i, O_CWP] = p[P_CWP_POWER]
        out[i, O_TF] = e_tf / T
        out[i, O_DH] = e_dh / T
        out[i, O_COIL] = q_coil_sum / T
        out[i, O_REJ] = q_rej_sum / T
        out[i, O_TCHW] = t_chw
        out[i, O_TCW] = tcw_sum / T
        out[i, O_EVAP] = evap
        out[i, O_DRIFT] = drift
        out[i, O_BLOW] = blow
        out[i, O_IT_E] = e_it / 3600.0
        out[i, O_STORED] = p[P_C_AIR] * ta + p[P_C_MASS] * tm - stored0
        out[i, O_HEAT_IN] = heat_in
        out[i, O_SUP_REM] = sup_removed
        out[i, O_ENV_IN] = env_in
        out[i, O_DB] = t_db
        out[i, O_WB] = t_wb
        # an outdoor sensor reads at most 100 %RH (the weather file's saturated hours round to ~100.008)
        out[i, O_ORH] = min(100.0, 100.0 * relative_humidity(t_db, w_out, pres))
        out[i, O_TM] = tm
        out[i, O_SFAN] = e_sfan / T
