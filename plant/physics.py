"""The simulator kernel: the plant's assets (`plant.assets`) coupled, compiled with numba and vectorised over
scenes. `air_loop_substep` (AirLoopManager) couples room air heat and moisture, `plant_loop_substep`
(PlantLoopManager) the chilled and condenser water, and `dc_step` (DCManager kernel) advances a batch of
scenes through one 15-minute control step in `n_sub` sub-steps. The arrays' layout is `plant.kernel_layout`.

Integration: the room air node is stiff (time constant ~100 s), so each sub-step solves the linear two-node
heat balance and the linear moisture balance *exactly* (`plant.two_node`: matrix exponential of the 2x2
system; scalar exponential for moisture) with the nonlinear couplings (coil limits, condensation, COP)
frozen at the sub-step start. Time integrals of the states are also exact, so the energy balance closes.

Units: temperatures C, power kW, heat capacity kJ/K, mass flow kg/s, time s, humidity ratio kg/kg.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.assets import (
    chiller_power,
    chw_pump_power,
    coil_capacity_limit,
    crac_coil,
    crac_fan,
    humidity_unit,
    mass_air_conductance,
    rack_inlet_temperature,
    rack_it_power,
    server_inlet_power,
    tower_effectiveness,
    tower_water,
)
from plant.kernel_layout import (
    A_CHW,
    A_DH,
    A_FLOW,
    A_LOOP_SP,
    A_TOWER,
    A_TSA,
    O_BLOW,
    O_CH,
    O_CHWP,
    O_COIL,
    O_CWP,
    O_DB,
    O_DH,
    O_DRIFT,
    O_ENV_IN,
    O_EVAP,
    O_FAN,
    O_FLOW,
    O_HEAT_IN,
    O_INLET,
    O_IT,
    O_IT_E,
    O_ORH,
    O_REJ,
    O_RH,
    O_SFAN,
    O_STORED,
    O_SUP_REM,
    O_TA,
    O_TCHW,
    O_TCW,
    O_TF,
    O_TM,
    O_TSA,
    O_WB,
    P_C_AIR,
    P_C_MASS,
    P_CHW_MAX,
    P_CHW_MIN,
    P_CHW_RESET,
    P_CWP_FLOW,
    P_CWP_POWER,
    P_F_AIR,
    P_FMIN,
    P_IT_SENS,
    P_K_MASS,
    P_LOOP_CV,
    P_LOOP_ON,
    P_M_AIR,
    P_M_OA,
    P_RECIRC,
    P_SFAN_POWER,
    P_SUBDIV,
    P_TW_DEFAULT,
    P_TW_FAN,
    P_UA,
    S_LOOP_I,
    S_TA,
    S_TCW,
    S_TM,
    S_W,
)
from plant.local_loop import fan_pi
from plant.psychro import (
    CP_AIR,
    CP_VAP,
    CP_WATER,
    H_FG,
    enthalpy,
    relative_humidity,
)
from plant.two_node import step as two_node_step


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
    ta1, tm1, ta_mean = two_node_step(a11, a12, a21, a22, b1, b2, ta, tm, h)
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
    default speed; plant_mode 1: chilled-water setpoint and tower fan are actions. The step is solved in
    `n_sub` x the scene's sub-step divisor sub-steps (a light room divides the 60 s sub-step). In a
    supervisory zone (`P_LOOP_ON`) the site's fan PI (`plant.local_loop`) sets the airflow every sub-step
    from the loop setpoint `act[:, A_LOOP_SP]`; the airflow action is ignored.
    """
    n_sub = n_sub * int(p[P_SUBDIV])
    h = dt_step / n_sub
    nb = state.shape[0]
    inlet_model = p[P_IT_SENS] > 0.0 or p[P_SFAN_POWER] > 0.0
    contained = p[P_RECIRC] < 1.0
    loop_on = p[P_LOOP_ON] > 0.5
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
        flow_sum = 0.0
        t_sa = ta
        loop_i = state[i, S_LOOP_I]
        frac = min(1.0, max(p[P_FMIN], act[i, A_FLOW]))
        for k in range(n_sub):
            t_db, w_out, pres, t_wb = _weather_at(wx, minute[i] + (k + 0.5) * h / 60.0)
            t_sa, cool_on, coil_wet, w_adp = crac_coil(p, ta, w, t_sa_set, t_chw, pres)
            cp = CP_AIR + CP_VAP * w
            if loop_on:  # the site's fan PI on its own reading at the sub-step start
                reading = rack_inlet_temperature(p, t_sa, ta) if p[P_LOOP_CV] > 0.5 else ta
                cmd, loop_i = fan_pi(p, reading, act[i, A_LOOP_SP], loop_i, h)
                m_sup, p_fan = crac_fan(p, cmd)
                frac = min(1.0, max(p[P_FMIN], cmd))
            if cool_on > 0.0:
                t_sa = coil_capacity_limit(p, t_sa, ta, m_sup, cp)
            g_dh, w_dh, vapour, p_dh = humidity_unit(p, act[i, A_DH], w, pres)
            # servers breathe the room air (or, in a contained aisle, supply + recirculated zone air):
            # inlet-dependent power frozen at the sub-step start
            if inlet_model:
                t_in = rack_inlet_temperature(p, t_sa, ta) if contained else ta
                p_chip, p_sfan, v_sfan = server_inlet_power(p, servers[i], p_base, t_in)
                k_mass = mass_air_conductance(p, v_sfan)
            else:
                p_chip, p_sfan, k_mass = p_base, 0.0, p[P_K_MASS]
            p_it = p_chip + p_sfan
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
            flow_sum += frac
        state[i, S_TA] = ta
        state[i, S_LOOP_I] = loop_i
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
        out[i, O_INLET] = rack_inlet_temperature(p, t_sa, ta)
        out[i, O_FLOW] = flow_sum / n_sub
