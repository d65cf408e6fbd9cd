"""The optional site points of a trend log that replace a template assumption: the metered CRAC fan and a
contained aisle's rack-inlet temperature."""

from __future__ import annotations

import numpy as np

from plant.identify.trendlog import TrendLog, TrendLogError


def metered_fan_kw(log: TrendLog, m_design: float) -> float:
    """The fan's power at full flow from its meter: least squares of P_fan = P_design f^3 (a metered point
    always overrides the template)."""
    p, f = log.values["crac_fan_power"], log.values["airflow"]
    if log.airflow_absolute:
        f = f / m_design
    ok = np.isfinite(p) & np.isfinite(f) & (f > 0.05)
    if not ok.any():
        raise TrendLogError("crac_fan_power", "no sample with both a fan power and an airflow above 5 %")
    f3 = f[ok] ** 3
    return float(max(np.sum(p[ok] * f3) / np.sum(f3 * f3), 0.01))


def recirculation(log: TrendLog) -> float | None:
    """r of the contained-aisle inlet, inlet - supply = r (zone - supply), by least squares (None without
    the rack_inlet_temperature point); refused outside [0, 1]."""
    if "rack_inlet_temperature" not in log.values:
        return None
    ti, tz, ts = (log.values[n] for n in ("rack_inlet_temperature", "zone_air_temperature",
                                          "supply_air_temperature"))  # fmt: skip
    ok = np.isfinite(ti) & np.isfinite(tz) & np.isfinite(ts)
    dz, di = tz[ok] - ts[ok], ti[ok] - ts[ok]
    if ok.sum() < 8 or float(np.sum(dz * dz)) < 1e-6:
        raise TrendLogError("rack_inlet_temperature", "too few samples with zone, supply and rack inlet")
    r = float(np.sum(di * dz) / np.sum(dz * dz))
    if not -0.05 <= r <= 1.05:
        raise TrendLogError(
            "rack_inlet_temperature",
            f"recirculation {r:.2f} outside 0..1 (the inlet should lie between supply and zone air)",
        )
    return min(max(r, 0.0), 1.0)
