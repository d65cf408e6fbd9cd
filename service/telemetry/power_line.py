"""The zone's IT power line from stored telemetry buckets: the one weighted least-squares fit both estimates
read.

    P_IT = a + b u [+ c (T_zone - T_mean) [+ d u (T_zone - T_mean)]]      (weights: samples per bucket)

on bucket means. The server-unit estimate (:mod:`service.telemetry.server_units`, which decides when the
zone's policy is regenerated) fits the inlet term ``c``; the plant-context estimate
(:mod:`service.telemetry.plant_context_estimate`, what the policy is told about its plant) fits ``c + d u``
(the inlet scales the whole line). The coefficients' covariance comes from the residuals, inflated for
serially correlated buckets: one independent bucket per `INDEPENDENT_S` of sample time (`n_eff`, which the
room heat balance and the ratio model use too). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INDEPENDENT_S = 3600.0  # one statistically independent bucket per hour of sample time
MIN_BUCKETS = 8
MIN_UTIL_STD = 0.03  # below this spread the line through (u, P) cannot be extrapolated to u = 1
MIN_ZONE_STD = 0.05  # K: below this zone-temperature spread no inlet slope is fitted


@dataclass(frozen=True)
class Bucket:
    """Sums of one stored telemetry bucket."""

    start: float
    n: int
    it_power_sum: float
    utilisation_sum: float
    per_unit_power_sum: float
    zone_temperature_sum: float | None  # None: the bucket's samples did not all carry a zone temperature


def n_eff(n: int, span: float) -> float:
    """Independent samples among `n` serially correlated ones spanning `span` s of sample time (>= 2)."""
    return max(2.0, min(float(n), span / INDEPENDENT_S + 1.0))


@dataclass(frozen=True)
class PowerLine:
    """A fitted power line: ``coef`` = a, b then the inlet terms fitted (c, or c and d; none when
    `t_mean` is None), in kW, kW per unit utilisation, kW/K and kW/K per unit utilisation."""

    coef: np.ndarray
    cov: np.ndarray  # covariance of `coef` (serial correlation included)
    s2: float  # residual variance of one bucket mean, kW^2
    t_mean: float | None  # the zone-temperature centre of the inlet terms (None: not fitted)
    t_window: float | None  # the window's mean zone temperature (None: not posted on every bucket)
    t_max: float | None  # the window's warmest bucket mean (None: not posted on every bucket)
    span: float  # sample time the window covers, s
    n: int


def fit_power_line(
    b: list[Bucket], utilisation_slope: bool, max_cond: float | None = None
) -> PowerLine | str:
    """Weighted least squares of the power line on the buckets `b`, or the reason it cannot be fitted. The
    inlet terms are fitted when every bucket carries a zone temperature with more than `MIN_ZONE_STD` of
    spread (`utilisation_slope`: the d term too). `max_cond`: refuse a normal matrix conditioned worse than
    this (None: only a singular one)."""
    if len(b) < MIN_BUCKETS:
        return f"{len(b)} buckets (need {MIN_BUCKETS})"
    n = np.array([x.n for x in b], dtype=np.float64)
    p = np.array([x.it_power_sum for x in b]) / n
    u = np.array([x.utilisation_sum for x in b]) / n
    spread = float(np.sqrt(np.cov(u, aweights=n)))
    if spread < MIN_UTIL_STD:
        return f"utilisation spread {spread:.3f} < {MIN_UTIL_STD}: the power line cannot be extrapolated to u = 1"
    cols = [np.ones_like(u), u]
    t_mean = t_window = t_max = None
    if all(x.zone_temperature_sum is not None for x in b):
        t = np.array([x.zone_temperature_sum for x in b]) / n
        t_window, t_max = float(np.average(t, weights=n)), float(np.max(t))
        if float(np.std(t)) > MIN_ZONE_STD:
            t_mean = t_window
            cols.append(t - t_mean)
            if utilisation_slope:
                cols.append(u * (t - t_mean))
    x = np.stack(cols, axis=1)
    w = n / n.sum()
    xtwx = x.T @ (x * w[:, None])
    if max_cond is not None and np.linalg.cond(xtwx) > max_cond:
        return "utilisation and zone temperature are collinear in the window"
    try:
        inv = np.linalg.inv(xtwx)
    except np.linalg.LinAlgError:
        return "utilisation and zone temperature are collinear in the window"
    coef = inv @ (x.T @ (w * p))
    resid = p - x @ coef
    s2 = float(np.sum(w * resid**2)) * len(b) / max(1, len(b) - x.shape[1])
    span = max(x_.start for x_ in b) - min(x_.start for x_ in b)
    cov = inv * (s2 / n_eff(len(b), span))
    return PowerLine(coef, cov, s2, t_mean, t_window, t_max, span, len(b))
