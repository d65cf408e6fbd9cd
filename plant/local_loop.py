"""The site's own fast loop of a supervisory zone: a fan/VAV PI controller inside the plant.

A zone with `local_loop.integration: supervisory` keeps the site's loop in charge of the CRAC fan: every
(divided) sub-step it reads the zone air or the rack inlet temperature (its own sensor: the true value, no
noise or lag) and commands the airflow fraction

    u = clip(Kp e + I, u_min, u_max),   e = T_read - T_set (K; warm -> more air),
    I <- clip(I + Kp h / Ti e, u_min, u_max)   unless u is saturated in the direction of e

(positional PI with conditional-integration anti-windup and a clamped integrator). The supervisory
commands are the loop's temperature setpoint and the supply-air setpoint; the achieved airflow is the
plant output `achieved_airflow_fraction`, which a BMS reads back as `previous_airflow_fraction`.
Direct zones (the default) never call this: the airflow fraction is the controller's action.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant.kernel_layout import P_LOOP_KP, P_LOOP_TI, P_LOOP_UMAX, P_LOOP_UMIN


@njit(cache=True)
def fan_pi(p: np.ndarray, reading: float, setpoint: float, integral: float, h: float) -> tuple[float, float]:
    """One update of the local fan PI over a sub-step of `h` s: (airflow fraction, new integral term)."""
    kp = p[P_LOOP_KP]
    lo = p[P_LOOP_UMIN]
    hi = p[P_LOOP_UMAX]
    e = reading - setpoint
    u_raw = kp * e + integral
    u = min(hi, max(lo, u_raw))
    if not ((u_raw > hi and e > 0.0) or (u_raw < lo and e < 0.0)):
        integral = min(hi, max(lo, integral + kp * h / p[P_LOOP_TI] * e))
    return u, integral
