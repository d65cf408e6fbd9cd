"""What an identification can be trusted for: extrapolated parameters, parameters on a bound, correlated
parameters and the free-run residual per operating mode.

- **Extrapolated** (`Extrapolation`): mu states the IT terms at full utilisation and at the reference inlet
  `INLET_REFERENCE_C`. The idle floor is the line's value at zero utilisation; when the log's lowest
  utilisation stays above `IDLE_REACH` that is an extrapolation of the logged line. The inlet slope (and the
  design load and idle floor, stated at that inlet) are extrapolations when the warmest logged server inlet
  stays `SLOPE_REACH_K` below the reference (a fan or leakage knee between them is not in the data; a
  contained aisle's servers breathe supply air and seldom come near it). Each mark carries the range of the
  data it rests on, and travels into the report, the calibrated scene's ``identification`` section and the
  site artefact's ``mu_estimator`` (docs/onboarding.md says what each consumer does with it).
- **On a bound**: a room parameter whose fit ended at its search bound (the least squares allows x20 either
  side of the template), so the data did not pin it down there.
- **Correlation**: the correlation of the fitted room parameters from the fit's Jacobian (Gauss-Newton
  covariance); pairs above `CORRELATED` are listed (their individual values are not separately identified).
- **Per mode**: each usable day is classed as an excitation day or a site-controls day by how much its supply
  air moved step to step, and the 24-h free-run RMSE is given per class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policy_artefact.plant_mu import INLET_REFERENCE_C, SLOPE_REACH_K

IDLE_REACH = 0.2  # the idle floor is measured, not extrapolated, only where utilisation went this low
BOUND_TOL = 1e-3  # log-space distance to a bound that counts as "on" it
CORRELATED = 0.9


@dataclass(frozen=True)
class Extrapolation:
    """A mu parameter the data do not reach: `quantity` was logged over [`low`, `high`] only."""

    parameter: str
    quantity: str  # "workload_utilisation" or "server_inlet_temperature"
    low: float
    high: float
    why: str

    def as_dict(self) -> dict[str, float | str]:
        return {"parameter": self.parameter, "quantity": self.quantity, "low": round(self.low, 4),
                "high": round(self.high, 4), "why": self.why}  # fmt: skip


@dataclass(frozen=True)
class BoundHit:
    """A fitted room parameter that ended on its search bound."""

    name: str
    value: float
    bound: float
    side: str  # "upper" | "lower"


@dataclass(frozen=True)
class ModeResidual:
    mode: str  # "excitation" | "site controls"
    days: list[int]
    rmse_mean: float
    rmse_worst: float


def extrapolations(util: np.ndarray | None, t_inlet: np.ndarray) -> list[Extrapolation]:
    """The marks for the training rows' utilisation and server inlet (finite values only)."""
    out: list[Extrapolation] = []
    t = t_inlet[np.isfinite(t_inlet)]
    if util is not None:
        u = util[np.isfinite(util)]
        if u.size and float(u.min()) > IDLE_REACH:
            out.append(Extrapolation(
                "idle_fraction", "workload_utilisation", float(u.min()), float(u.max()),
                f"the lowest logged utilisation is {u.min():.2f} (> {IDLE_REACH:g}): the floor at 0 is the "
                "logged line extended",
            ))  # fmt: skip
    if util is not None and t.size and float(t.max()) < INLET_REFERENCE_C - SLOPE_REACH_K:
        why = (f"the warmest logged server inlet is {t.max():.1f} C: a fan or leakage knee between it and "
               f"{INLET_REFERENCE_C:g} C (where mu is stated) is not in the data")  # fmt: skip
        names = ["inlet_sensitivity", "it_design_load", "airflow_per_it_kw"]  # m/D divides by D at 25 C
        if not any(e.parameter == "idle_fraction" for e in out):
            names.append("idle_fraction")
        out += [
            Extrapolation(n, "server_inlet_temperature", float(t.min()), float(t.max()), why) for n in names
        ]
    return out


def bound_hits(names: tuple[str, ...], z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[BoundHit]:
    """Room parameters (log-space `z`) within `BOUND_TOL` of their bound."""
    out = []
    for i, n in enumerate(names):
        if z[i] >= hi[i] - BOUND_TOL:
            out.append(BoundHit(n, float(np.exp(z[i])), float(np.exp(hi[i])), "upper"))
        elif z[i] <= lo[i] + BOUND_TOL:
            out.append(BoundHit(n, float(np.exp(z[i])), float(np.exp(lo[i])), "lower"))
    return out


def correlations(names: tuple[str, ...], jac: np.ndarray) -> list[tuple[str, str, float]]:
    """Parameter pairs whose Gauss-Newton correlation exceeds `CORRELATED` in magnitude (all pairs when
    fewer than three parameters), from the Jacobian of the residual; the chunk offsets are profiled out."""
    cov = np.linalg.pinv(jac.T @ jac)
    k = len(names)
    sd = np.sqrt(np.maximum(np.diag(cov)[:k], 1e-300))
    corr = cov[:k, :k] / np.outer(sd, sd)
    pairs = [(names[i], names[j], float(corr[i, j])) for i in range(k) for j in range(i + 1, k)]
    return [p for p in pairs if abs(p[2]) >= CORRELATED or k < 3]


def day_modes(tsa: np.ndarray, days: np.ndarray, usable: list[int]) -> dict[int, str]:
    """Excitation days move the supply air step to step clearly more than the site's own controls do: a
    day's RMS step change above the midpoint of the log's range (when that range spans x2) is
    ``excitation``; a log without that contrast is one mode (``excitation`` if it moves >= 0.1 C a step)."""
    rms = {}
    for d in usable:
        x = tsa[days == d]
        dx = np.diff(x[np.isfinite(x)])
        rms[d] = float(np.sqrt(np.mean(dx**2))) if dx.size else 0.0
    lo, hi = min(rms.values()), max(rms.values())
    if hi > 2.0 * max(lo, 1e-6):
        cut = 0.5 * (lo + hi)
        return {d: "excitation" if r >= cut else "site controls" for d, r in rms.items()}
    return {d: "excitation" if hi >= 0.1 else "site controls" for d in rms}


def per_mode(modes: dict[int, str], rmse_by_day: dict[int, float]) -> list[ModeResidual]:
    out = []
    for m in ("site controls", "excitation"):
        ds = sorted(d for d in rmse_by_day if modes.get(d) == m and math.isfinite(rmse_by_day[d]))
        if ds:
            r = np.array([rmse_by_day[d] for d in ds])
            out.append(ModeResidual(m, ds, float(r.mean()), float(r.max())))
    return out
