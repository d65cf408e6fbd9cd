"""The envelope's one-step prediction of the zone (:mod:`.envelope`): which supply-air setpoints keep the
zone inside [floor, cap] at the end of the coming step.

Energy balance with the measured coil rise ``dT = zone - supply air``: the zone runs ``dT`` above the supply
air and ``dT`` scales with the IT load over the airflow. The load of the coming step is known (the
utilisation read now schedules it; :mod:`policy_artefact.load_model` turns it into IT power), so a step
load is predicted instead of found a step later (a 1.0 -> 0.5 step down in a light room put the zone 2.65 C
below its band when the prediction held the load).

- **Direct** zones: the airflow is the layer's own setpoint; ``dT`` scales with old / proposed airflow, from
  each of the references (the last setpoints and the ones before: the reading may not show the last move).
- **Supervisory** zones: the site's loop owns the fan and holds the zone at its setpoint while its airflow
  has room; the zone leaves that setpoint only with the loop at a limit: ``zone = supply + Q / f`` at
  ``f_min`` (too cold: the overcooling after a load step down) or ``f_max`` (too warm), with the heat
  ``Q = f_now dT`` from the airflow the loop runs now (read back) scaled by the coming load.
"""

from __future__ import annotations

import math


def supply_range(
    refs: list[list[float]],
    i: int,
    a: int | None,
    f: float | None,
    temp: float,
    d_t: float,
    floor: float,
    cap: float,
    load: float = 1.0,
) -> tuple[float, float]:
    """The supply setpoints (index ``i``) predicted to keep a direct zone within [floor, cap] at airflow
    ``f`` (index ``a``; None: unchanged) and the coming load ``load`` (over the last step's), from every
    reference: zone = supply setpoint + shift."""
    lo, hi = -math.inf, math.inf
    for ref in refs:
        ratio = 1.0 if a is None or f is None else max(ref[a], 1e-3) / max(f, 1e-3)
        shift = temp - ref[i] + d_t * (ratio * load - 1.0)
        lo, hi = max(lo, floor - shift), min(hi, cap - shift)
    return lo, hi


def loop_supply_range(
    f_now: float, f_min: float, f_max: float, d_t: float, floor: float, cap: float, load: float = 1.0
) -> tuple[float, float]:
    """The supply setpoints that keep a supervisory zone within [floor, cap] whatever airflow in
    [``f_min``, ``f_max``] its loop picks: the loop at its minimum must not overcool the zone, at its
    maximum not leave it too warm."""
    heat = max(f_now, 1e-3) * d_t * load  # airflow fraction x K: the coming step's heat to the air
    return floor - heat / max(f_min, 1e-3), cap - heat / max(f_max, 1e-3)
