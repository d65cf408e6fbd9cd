"""Moist-air psychrometrics (ASHRAE Handbook Fundamentals 2017, ch. 1), SI units.

Scalar functions are numba-compiled so the simulator kernel can call them; `*_array` helpers vectorise them
for numpy callers. Temperatures in C, pressure in Pa, humidity ratio W in kg water / kg dry air, enthalpy in
kJ/kg dry air, relative humidity as a fraction 0..1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, vectorize

P_STD = 101325.0  # Pa
CP_AIR = 1.006  # kJ/(kg K), dry air
CP_VAP = 1.86  # kJ/(kg K), water vapour
H_FG0 = 2501.0  # kJ/kg, latent heat at 0 C
H_FG = 2450.0  # kJ/kg, latent heat near room temperature (condensation / evaporation)
CP_WATER = 4.186  # kJ/(kg K), liquid water
RATIO_MW = 0.621945  # molecular weight ratio water / dry air
AIR_DENSITY = 1.18  # kg/m3, the room's air (~25 C at sea level): its mass and heat capacity in a scene
# kg/m3, standard air (20 C, 101.325 kPa: 1.204): the density that volumetric airflow ratings and BMS points
# (m3/s, m3/h, CFM) are conventionally stated at, so a trend log's volumetric airflow converts to kg/s with it,
# not with the room's 1.18 (a deliberately different quantity; plant.identify.trendlog)
STANDARD_AIR_DENSITY = 1.2


@njit(cache=True, fastmath=False)
def saturation_pressure(t: float) -> float:
    """Saturation vapour pressure over water (t >= 0) or ice (t < 0), Pa (Hyland & Wexler 1983)."""
    tk = t + 273.15
    if t >= 0.0:
        ln_p = (
            -5.8002206e3 / tk
            + 1.3914993
            - 4.8640239e-2 * tk
            + 4.1764768e-5 * tk * tk
            - 1.4452093e-8 * tk * tk * tk
            + 6.5459673 * math.log(tk)
        )
    else:
        ln_p = (
            -5.6745359e3 / tk
            + 6.3925247
            - 9.677843e-3 * tk
            + 6.2215701e-7 * tk * tk
            + 2.0747825e-9 * tk * tk * tk
            - 9.484024e-13 * tk * tk * tk * tk
            + 4.1635019 * math.log(tk)
        )
    return math.exp(ln_p)


@njit(cache=True)
def humidity_ratio_from_vapour_pressure(pw: float, p: float) -> float:
    return RATIO_MW * pw / (p - pw)


@njit(cache=True)
def saturation_humidity_ratio(t: float, p: float) -> float:
    """Humidity ratio of saturated air at t, kg/kg."""
    return humidity_ratio_from_vapour_pressure(saturation_pressure(t), p)


@njit(cache=True)
def relative_humidity(t: float, w: float, p: float) -> float:
    """Relative humidity (0..1) from dry-bulb t and humidity ratio w."""
    pw = p * w / (RATIO_MW + w)
    return pw / saturation_pressure(t)


@njit(cache=True)
def humidity_ratio_from_rh(t: float, rh: float, p: float) -> float:
    return humidity_ratio_from_vapour_pressure(rh * saturation_pressure(t), p)


@njit(cache=True)
def enthalpy(t: float, w: float) -> float:
    """Moist-air specific enthalpy, kJ/kg dry air."""
    return CP_AIR * t + w * (H_FG0 + CP_VAP * t)


@njit(cache=True)
def saturated_temperature_from_enthalpy(h: float, p: float, t_guess: float) -> float:
    """Temperature of saturated air with enthalpy h (Newton iteration on h_sat(t) = h)."""
    t = t_guess
    for _ in range(8):
        ws = saturation_humidity_ratio(t, p)
        f = enthalpy(t, ws) - h
        # d h_sat / dt by a small secant
        ws2 = saturation_humidity_ratio(t + 0.01, p)
        df = (enthalpy(t + 0.01, ws2) - enthalpy(t, ws)) / 0.01
        step = f / df
        t -= step
        if abs(step) < 1e-6:
            break
    return t


@njit(cache=True)
def wet_bulb_temperature(t: float, w: float, p: float) -> float:
    """Thermodynamic wet-bulb temperature by bisection on the ASHRAE wet-bulb equation (eq. 33/35)."""
    lo = -60.0
    hi = t
    for _ in range(60):
        twb = 0.5 * (lo + hi)
        ws = saturation_humidity_ratio(twb, p)
        if twb >= 0.0:
            w_calc = ((H_FG0 - 2.326 * twb) * ws - CP_AIR * (t - twb)) / (H_FG0 + CP_VAP * t - CP_WATER * twb)
        else:
            w_calc = ((2830.0 - 0.24 * twb) * ws - CP_AIR * (t - twb)) / (2830.0 + CP_VAP * t - 2.1 * twb)
        if w_calc > w:
            hi = twb
        else:
            lo = twb
        if hi - lo < 1e-5:
            break
    return 0.5 * (lo + hi)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def _wet_bulb_vec(t: float, w: float, p: float) -> float:  # pragma: no cover - thin numba wrapper
    return wet_bulb_temperature(t, w, p)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def _w_from_rh_vec(t: float, rh: float, p: float) -> float:  # pragma: no cover
    return humidity_ratio_from_rh(t, rh, p)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def _rh_vec(t: float, w: float, p: float) -> float:  # pragma: no cover
    return relative_humidity(t, w, p)


def wet_bulb_array(t: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    return _wet_bulb_vec(np.asarray(t, float), np.asarray(w, float), np.asarray(p, float))


def humidity_ratio_from_rh_array(t: np.ndarray, rh: np.ndarray, p: np.ndarray) -> np.ndarray:
    return _w_from_rh_vec(np.asarray(t, float), np.asarray(rh, float), np.asarray(p, float))


def relative_humidity_array(t: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    return _rh_vec(np.asarray(t, float), np.asarray(w, float), np.asarray(p, float))


def dew_point_humidity_ratio_array(t_dew: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Humidity ratio of air whose dew point is t_dew."""
    return humidity_ratio_from_rh_array(t_dew, np.ones_like(np.asarray(t_dew, float)), p)
