"""Grey-box room model for identification: the plant's two-node heat balance with measured inputs.

    C_a dT_a/dt = f P_IT + P_fan + K (T_m - T_a) + G (T_out - T_a) - m_dot c_p (T_a - T_supply)
    C_m dT_m/dt = (1 - f) P_IT - K (T_m - T_a)

is the heat balance of `plant.physics.air_loop_substep` (G = envelope UA + infiltration m_oa c_p). The
supply-air temperature, airflow, IT power and outdoor dry bulb are measured inputs, held constant over each
sample interval (a trend row holds the interval's values at its end); the solution over an interval is
exact (`plant.two_node.step_batch`, the kernel's 2x2 solution over arrays), so any sample period and
irregular gaps are handled. The air node's time
constant (~30 s) is far below a 15-minute sample, so C_a and f stay at the template scene's values; what the
log pins down is the airflow scale, the mass capacity and conductance, the envelope conductance and, when
the fan power is not logged, the fan's design power (its heat is P_fan = P_design x speed^3).

The IT power model is fitted separately from its own measurements. Servers breathe the room air, so their
inlet is the zone air temperature:  P_IT = (a + b u) (1 + s max(0, T_zone - T_knee)), the knee profiled over
the data (leakage and fans start at a threshold; one below the data is the linear model), and mu's D, phi
and s are stated at the reference inlet T_0 = `INLET_REFERENCE_C` (a threshold below the operating range
cannot be located from data that never cross it, so mu is stated where the data are).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant import two_node
from plant.identify.parameters import CP_SUPPLY_AIR, INLET_REFERENCE_C


@dataclass(frozen=True)
class Inputs:
    """Per-interval inputs of `n` chunks x `T` intervals (NaN-free; `valid` masks the padding)."""

    dt: np.ndarray  # s
    t_supply: np.ndarray  # C
    flow: np.ndarray  # airflow: fraction of design, or kg/s when `absolute`
    p_it: np.ndarray  # kW
    t_out: np.ndarray  # C
    p_fan: np.ndarray | None  # kW, measured (None: modelled from the fan's design power)
    t_zone: np.ndarray  # C, measured at each interval end (the first column is the initial state)
    valid: np.ndarray  # bool, the interval exists
    absolute: bool


@dataclass(frozen=True)
class RoomParams:
    m_design: float  # kg/s at airflow fraction 1 (ignored when the airflow is logged in kg/s)
    c_mass: float  # kJ/K
    k_mass: float  # kW/K
    g_env: float  # kW/K
    fan_kw: float  # kW at full speed (heat into the room air)
    c_air: float  # kJ/K (template)
    f_air: float  # 1 (template)


def _terms(p: RoomParams, x: Inputs, j: int) -> tuple[np.ndarray, np.ndarray]:
    m = x.flow[:, j] if x.absolute else x.flow[:, j] * p.m_design
    g_sup = m * CP_SUPPLY_AIR
    fan = (
        x.p_fan[:, j]
        if x.p_fan is not None
        else p.fan_kw * (x.flow[:, j] if not x.absolute else m / p.m_design) ** 3
    )
    return g_sup, fan


def mass_temperature(p: RoomParams, x: Inputs, j: int, t_air: np.ndarray) -> np.ndarray:
    """The mass temperature for which the air node is in quasi-steady state at `t_air` (chunk starts)."""
    g_sup, fan = _terms(p, x, j)
    net = (
        g_sup * (t_air - x.t_supply[:, j]) + p.g_env * (t_air - x.t_out[:, j]) - p.f_air * x.p_it[:, j] - fan
    )
    return t_air + net / p.k_mass


def simulate(
    p: RoomParams, x: Inputs, tm_offset: np.ndarray | None = None, means: np.ndarray | None = None
) -> np.ndarray:
    """Free-run zone air temperature at every interval end (n x T), from the measured first value; the
    mass node starts where the air node is quasi-steady, plus `tm_offset` (K, per chunk) when fitted.
    `means` (n x T), if given, receives the exact time mean of the air temperature over each interval."""
    n, steps = x.dt.shape
    out = np.full((n, steps), np.nan)
    ta = x.t_zone[:, 0].copy()
    tm = mass_temperature(p, x, 0, ta) + (0.0 if tm_offset is None else tm_offset)
    out[:, 0] = ta
    ca, cm, k, f = p.c_air, p.c_mass, p.k_mass, p.f_air
    for j in range(1, steps):
        g_sup, fan = _terms(p, x, j)
        a11 = -(k + g_sup + p.g_env) / ca
        a12 = k / ca
        a21 = k / cm
        a22 = -k / cm
        b1 = (g_sup * x.t_supply[:, j] + p.g_env * x.t_out[:, j] + fan + f * x.p_it[:, j]) / ca
        b2 = (1.0 - f) * x.p_it[:, j] / cm
        ta_new, tm_new, mean = two_node.step_batch(
            a11, a12, a21, a22, b1, b2, ta, tm, x.dt[:, j], with_mean=means is not None
        )
        ok = x.valid[:, j]
        if means is not None and mean is not None:  # the exact time mean over the interval
            means[:, j] = np.where(ok, mean, np.nan)
        ta = np.where(ok, ta_new, ta)
        tm = np.where(ok, tm_new, tm)
        out[:, j] = np.where(ok, ta, np.nan)
    return out


def _features(util: np.ndarray, t_inlet: np.ndarray, knee: float) -> np.ndarray:
    h = np.maximum(0.0, t_inlet - knee)
    return np.stack([np.ones_like(util), util, h, util * h], axis=1)


def fit_it_power(p_it: np.ndarray, util: np.ndarray, t_inlet: np.ndarray) -> np.ndarray:
    """Least squares of P = (a + b u) (1 + s max(0, T - knee)) as the linear [1, u, h, u h] in
    h = max(0, T - knee), with the knee profiled on a 0.25 K grid over the inlet range. A knee inside the
    data is one more parameter: it is kept only if it pays for itself by BIC (n ln(SSE/n) + ln n) and
    power rises above it (leakage and fans never lower it); otherwise the linear model (a knee below the
    data). Returns (a, b, c, d, knee)."""
    n = p_it.size
    lo, hi = np.percentile(t_inlet, [5, 95])
    knees = np.concatenate([[float(t_inlet.min()) - 0.01], np.arange(np.floor(lo * 4) / 4, hi, 0.25)])
    best: np.ndarray | None = None
    best_score = math.inf
    for i, knee in enumerate(knees):
        x = _features(util, t_inlet, float(knee))
        coef, *_ = np.linalg.lstsq(x, p_it, rcond=None)
        if i > 0 and coef[2] + coef[3] <= 0.0:
            continue
        sse = max(float(np.sum((x @ coef - p_it) ** 2)), 1e-12)
        score = n * math.log(sse / n) + (math.log(n) if i > 0 else 0.0)
        if score < best_score:
            best, best_score = np.append(coef, knee), score
    assert best is not None  # the linear candidate is always scored
    return best


def it_power_predict(theta: np.ndarray, util: np.ndarray, t_inlet: np.ndarray) -> np.ndarray:
    return _features(util, t_inlet, float(theta[4])) @ theta[:4]


def it_at_reference(theta: np.ndarray) -> tuple[float, float, float]:
    """(design load kW, idle fraction, inlet sensitivity 1/K) at the reference inlet `INLET_REFERENCE_C`:
    power at u = 1, power at u = 0 over it, and the slope at u = 1 (right derivative) over it."""
    a, b, c, d, knee = (float(v) for v in theta)
    h = max(0.0, INLET_REFERENCE_C - knee)
    load = a + b + (c + d) * h
    slope = (c + d) if knee <= INLET_REFERENCE_C else 0.0
    return load, (a + c * h) / load, slope / load
