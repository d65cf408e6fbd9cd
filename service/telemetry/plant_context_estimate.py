"""The plant-context estimate: the whole identified mu (policy_artefact.plant_mu) from a zone's telemetry and
its served actions, which decides what the policy is told about its plant. An artefact with plant-context
inputs reads its ``ok`` (and blends its ``uncertain``) estimates (service.policies.plant_context); the zone
view shows it (stored as ``zones.mu_vector``). It never regenerates the policy: the server-unit estimate
(:func:`service.telemetry.server_units.decide`) does.

Two fits over the stored buckets of the mu window (a day by default):

* **IT terms** from the power line of :mod:`service.telemetry.power_line`,
  ``P_IT = a + b u + (c + d u)(T_zone - T_mean)``, restated at the reference inlet ``INLET_REFERENCE_C``
  (25 C) as the offline identification states them, with h = 25 - T_mean: design load
  ``D = a + b + (c + d) h``, idle fraction ``(a + c h) / D``, inlet sensitivity ``100 (c + d) / D`` %/K
  (no inlet terms without zone-temperature spread). The zone air temperature stands in for
  the server inlet (servers breathe the room air; a hot-aisle leak or a lagging sensor flattens the slope).
  A linear c is the slope over the window's temperatures: a leakage or fan knee inside them is averaged.
  A window whose warmest zone air stays `SLOPE_REACH_K` below 25 C (`knee_unseen`) leaves the sensitivity `uncertain`:
  a knee above every temperature it saw is not in its data.
* **Room terms** from the room's heat balance over each interval between consecutive samples (trapezoid
  means, intervals up to `MAX_GAP_S`):

      P_IT = m_design (y - phi f^3) - G (T_out - T_zone) + C dT_zone/dt,    y = c_p f (T_zone - T_supply)

  with f the airflow fraction the service served (the step record before each sample), the coil's heat
  m_design y, the CRAC fan's heat m_design phi f^3 (affinity law), the envelope G and the storage C; no
  intercept. ``airflow_per_it_kw = m_design / D``, ``thermal_capacity = C``. The fan heat is tied to the
  airflow by a specific fan heat phi (`SPECIFIC_FAN_HEAT`, kW per kg/s of design airflow), or measured
  where the samples carry the fan's power (`crac_fan_power`). Fitted free, F f^3 is nearly collinear with
  m_design y under the near-constant airflow of a policy riding the band, and a day's window put F anywhere in -255..+125 kW with m_design off by up to
  45 % on the training variants. phi's own spread (`SPECIFIC_FAN_HEAT_SPREAD`) is added to m_design's error.
  Unmodelled heat (a humidity unit's) biases m_design; a zone sensor lagging the supply air biases C most.

Each parameter has a standard error (least squares, residuals inflated for serial correlation: one
independent bucket per `power_line.INDEPENDENT_S` of sample time, as the server-unit estimate) and a
status (its tolerance is the parameter's `MuParameter.tolerance`):
``not_identifiable`` (too few buckets or intervals, no excitation, a fit that cannot separate it, or an
error beyond `UNIDENTIFIED` tolerances), ``uncertain`` (error beyond the tolerance),
``outside_envelope`` (a confident estimate outside the envelope: the artefact's trained server units x peak
kW for the design load, the physical range otherwise) or ``ok``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policy_artefact.plant_mu import (
    CP_SUPPLY_AIR,
    INLET_REFERENCE_C,
    MU_BY_NAME,
    MU_NAMES,
    SPECIFIC_FAN_HEAT,
    SPECIFIC_FAN_HEAT_SPREAD,
    UNIDENTIFIED,
    knee_unseen,
)
from service.telemetry.power_line import MIN_ZONE_STD, Bucket, fit_power_line, n_eff

MAX_GAP_S = 1800.0  # two samples further apart than this do not form a heat-balance interval
MIN_INTERVALS = 24  # six hours of 15-minute intervals
STORAGE_LAGS = 8  # the storage FIR spans 2 h of 15-minute intervals (the mass lags the air by 10-60 min)
# std of the coil heat m y over the design load below which the airflow scale is not identifiable: with
# the fan heat tied (`SPECIFIC_FAN_HEAT`) a window of near-constant airflow still reads the level of m (within 3 % on
# every training variant's day windows), but one without any coil variation has nothing to separate it
# from the envelope and the storage
MIN_COIL_SPREAD_ANY = 0.025
MIN_RATE_K_PER_H = 0.05  # std of dT_zone/dt below which the storage term is not identifiable
# the storage is read through the zone air's rate, not the mass's: within 15 % on the synthetic two-node
# rooms under PRBS excitation, but -28..+25 % (standard errors 3-17 %) on family a's training variants under
# the policy's own control (plant/scenarios/training-variants.yaml): an estimate is never better than uncertain
CAPACITY_CAVEAT = "read through the zone air's rate (15-minute samples): -28..+25 % off on the training variants, beyond its error"
ENVELOPE_Z = 2.0  # outside the envelope (or not above zero) by more than this many standard errors
REFERENCE_NEAR_K = 0.5  # IT terms without a fitted slope are stated at 25 C only when the window is this near


@dataclass(frozen=True)
class CoilBucket:
    """Sums over one bucket's samples that carried the served airflow and the zone, supply and outdoor
    temperatures (what the heat balance needs)."""

    start: float
    n: int
    time_offset_sum: float  # sum of (sample time - start), s
    it_power_sum: float  # kW
    heat_sum: float  # sum of f (T_zone - T_supply), K
    fan_sum: float  # sum of f^3
    envelope_sum: float  # sum of (T_out - T_zone), K
    zone_temperature_sum: float  # C
    fan_power_sum: float = 0.0  # sum of the measured CRAC fan power (`crac_fan_power`), kW
    fan_power_n: int = 0  # samples that carried it


@dataclass(frozen=True)
class ParameterEstimate:
    name: str
    unit: str
    estimate: float | None
    stderr: float | None
    status: str  # ok | uncertain | not_identifiable | outside_envelope
    low: float  # the envelope the status is judged against
    high: float
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "estimate": self.estimate,
            "stderr": self.stderr,
            "status": self.status,
            "envelope": [self.low, self.high],
            "reason": self.reason,
        }


@dataclass(frozen=True)
class PlantContextEstimate:
    """The zone's identified mu at sample time `t`: one estimate per `MU_NAMES` parameter, with the
    nuisance terms of the room fit (``as_dict`` is what ``zones.mu_vector`` stores and the API serves)."""

    t: float  # sample time of the estimate
    window_s: float
    n_buckets: int
    n_intervals: int
    parameters: list[ParameterEstimate] = field(default_factory=list)
    nuisance: dict[str, float] = field(default_factory=dict)  # F kW, G kW/K, m_design kg/s

    def as_dict(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "window_s": self.window_s,
            "n_buckets": self.n_buckets,
            "n_intervals": self.n_intervals,
            "inlet": "zone_air_temperature stands in for the server inlet",
            "parameters": [p.as_dict() for p in self.parameters],
            "nuisance": self.nuisance,
        }

    def by_name(self) -> dict[str, ParameterEstimate]:
        return {p.name: p for p in self.parameters}


def _judge(
    name: str,
    x: float | None,
    se: float | None,
    envelope: tuple[float, float],
    reason: str = "",
    caveat: str = "",
) -> ParameterEstimate:
    """The status of one estimate; `reason` explains a refusal or doubt, a `caveat` (a known bias) makes an
    otherwise sure estimate `uncertain`."""
    v = MU_BY_NAME[name]
    lo, hi = envelope
    if x is None or se is None or not (math.isfinite(x) and math.isfinite(se)):
        return ParameterEstimate(name, v.unit, None, None, "not_identifiable", lo, hi, reason)
    scale = v.tolerance if v.absolute else v.tolerance * max(abs(x), 1e-9)
    if se > UNIDENTIFIED * scale:
        why = f"{x:.3g} +- {se:.3g} {v.unit}: the error exceeds {UNIDENTIFIED * scale:.3g}" + (
            f" ({reason})" if reason else ""
        )
        return ParameterEstimate(name, v.unit, None, None, "not_identifiable", lo, hi, why)
    if not v.absolute and x - ENVELOPE_Z * se <= 0.0:  # a positive quantity the data cannot bound above 0
        why = f"{x:.3g} +- {se:.3g} {v.unit}: not bounded above zero" + (f" ({reason})" if reason else "")
        return ParameterEstimate(name, v.unit, None, None, "not_identifiable", lo, hi, why)
    if x < lo - ENVELOPE_Z * se or x > hi + ENVELOPE_Z * se:
        why = f"{x:.4g} +- {se:.2g} {v.unit} outside [{lo:g}, {hi:g}]: flagged; the policy reads the range's edge"
        return ParameterEstimate(name, v.unit, x, se, "outside_envelope", lo, hi, why)
    status = "ok" if se <= scale and not caveat else "uncertain"
    why = caveat or (reason if status != "ok" else "")
    return ParameterEstimate(name, v.unit, x, se, status, lo, hi, why)


@dataclass(frozen=True)
class _RoomFit:
    coef: np.ndarray  # m_design kg/s, G kW/K, then the storage FIR c_0..c_{L-1} kJ/K
    cov: np.ndarray
    n: int
    coil_std: float  # std of m_design's regressor, c_p y less the assumed phi f^3 (kW per kg/s)
    rate_std: float  # std of dT_zone/dt over the intervals, K/h
    se_phi: float  # m_design's error from the specific fan heat's spread, kg/s
    metered: float  # share of the intervals whose fan heat was measured (`crac_fan_power`)


def _room_fit(
    coil: list[CoilBucket], phi: float = SPECIFIC_FAN_HEAT, phi_spread: float = SPECIFIC_FAN_HEAT_SPREAD
) -> _RoomFit | str:
    """Least squares of the interval heat balance, or the reason it cannot be fitted. The storage is
    ``sum_j c_j dT_zone/dt(interval k - j)`` over `STORAGE_LAGS` intervals: the equipment mass follows the
    zone air with a lag of tens of minutes, so the air's own rate alone reads a fraction of the capacity
    (~a third at 15-minute samples); the FIR's sum is the capacity."""
    c = sorted((x for x in coil if x.n > 0), key=lambda x: x.start)
    ivals: list[tuple[float, float, float, float, float, float, float | None] | None] = []
    for p, q in itertools.pairwise(c):
        tp, tq = p.start + p.time_offset_sum / p.n, q.start + q.time_offset_sum / q.n
        dt = tq - tp
        if not 0.0 < dt <= MAX_GAP_S:
            ivals.append(None)
            continue

        def mean(attr: str, p: CoilBucket = p, q: CoilBucket = q) -> float:
            return 0.5 * (getattr(p, attr) / p.n + getattr(q, attr) / q.n)

        rate = (q.zone_temperature_sum / q.n - p.zone_temperature_sum / p.n) / dt
        # the fan's heat measured where every sample of both buckets carried it, else None (assumed)
        metered = p.fan_power_n == p.n and q.fan_power_n == q.n
        fan_kw = 0.5 * (p.fan_power_sum / p.n + q.fan_power_sum / q.n) if metered else None
        ivals.append(
            (tq, mean("it_power_sum"), mean("heat_sum"), mean("fan_sum"), mean("envelope_sum"), rate, fan_kw)
        )
    rows: list[list[float]] = []
    times: list[float] = []
    fan: list[float] = []  # the interval's f^3 where its fan heat is assumed, 0 where it is measured
    n_metered = 0
    for k in range(STORAGE_LAGS - 1, len(ivals)):
        here = ivals[k]
        lagged = ivals[k - STORAGE_LAGS + 1 : k + 1]
        if here is None or any(x is None for x in lagged):
            continue
        rates = [x[5] for x in reversed(lagged) if x is not None]
        if here[6] is not None:  # measured: P_IT + P_fan = m y - G (T_out - T_zone) + storage
            rows.append([here[1] + here[6], CP_SUPPLY_AIR * here[2], -here[4], *rates])
            fan.append(0.0)
            n_metered += 1
        else:
            rows.append([here[1], CP_SUPPLY_AIR * here[2] - phi * here[3], -here[4], *rates])
            fan.append(here[3])
        times.append(here[0])
    if len(rows) < MIN_INTERVALS:
        return (
            f"{len(rows)} heat-balance intervals with {STORAGE_LAGS - 1} before them (need {MIN_INTERVALS}; "
            "each needs the served airflow and the zone, supply and outdoor temperatures)"
        )
    a = np.array(rows)
    p_it, x = a[:, 0], a[:, 1:]
    xtx = x.T @ x
    if not np.all(np.isfinite(xtx)) or np.linalg.cond(xtx) > 1e14:
        return "the served airflow, the coil temperature difference and the outdoor temperature are collinear"
    inv = np.linalg.inv(xtx)
    coef = inv @ (x.T @ p_it)
    resid = p_it - x @ coef
    s2 = float(resid @ resid) / max(1, len(rows) - x.shape[1])
    cov = inv * s2 * (len(rows) / n_eff(len(rows), max(times) - min(times)))
    # phi's spread: d coef / d phi = inv X^T (m f^3) (the fan heat moves with phi at the fitted m)
    dm = float((inv @ (x.T @ (coef[0] * np.array(fan))))[0])
    rate_std = float(np.std(x[:, 2])) * 3600.0
    share = n_metered / len(rows)
    return _RoomFit(coef, cov, len(rows), float(np.std(x[:, 0])), rate_std, abs(dm) * phi_spread, share)


@dataclass(frozen=True)
class _ItFit:
    coef: np.ndarray  # a, b, c, d of P = a + b u + (c + d u)(T - T_mean)
    cov: np.ndarray
    t_mean: float | None  # None: no temperature terms (too little spread)
    t_window: float | None  # the window's mean zone temperature (None: not posted)
    t_max: float | None  # the window's warmest bucket mean (None: not posted)


def _it_fit(b: list[Bucket]) -> _ItFit | str:
    """The power line ``P = a + b u + (c + d u)(T_zone - T_mean)`` (`fit_power_line` with its u term): the
    inlet scales the whole power line (leakage and fans multiply it), as in
    ``plant.identify.greybox.fit_it_power`` with its knee below the data. Without inlet terms c = d = 0."""
    line = fit_power_line(b, utilisation_slope=True, max_cond=1e12)
    if isinstance(line, str):
        return line
    coef, cov = line.coef, line.cov
    if line.t_mean is None:
        coef, full = np.append(coef, [0.0, 0.0]), np.zeros((4, 4))
        full[:2, :2] = cov
        cov = full
    return _ItFit(coef, cov, line.t_mean, line.t_window, line.t_max)


def estimate_plant_context(
    buckets: Iterable[Bucket],
    coil: Iterable[CoilBucket],
    t_end: float,
    window_s: float,
    design_envelope: tuple[float, float] | None = None,
    context_envelopes: Mapping[str, tuple[float, float]] | None = None,
    fan_heat: tuple[float, float] = (SPECIFIC_FAN_HEAT, SPECIFIC_FAN_HEAT_SPREAD),
) -> PlantContextEstimate:
    """mu's five parameters from the buckets starting in [t_end - window, t_end). `design_envelope`: the
    artefact's trained design load range, kW (server units x peak kW); `context_envelopes`: parameter ->
    the trained range of the artefact's plant-context input of it (policy_artefact.plant_context: the
    airflow per kW in kg/s/kW, the inlet sensitivity in %/K); else the physical ranges.
    `fan_heat`: the specific fan heat and its spread, kW per kg/s (Settings.crac_specific_fan_heat)."""
    inside = [x for x in buckets if t_end - window_s <= x.start < t_end and x.n > 0]
    coil_in = [x for x in coil if t_end - window_s <= x.start < t_end and x.n > 0]
    env = {n: (MU_BY_NAME[n].low, MU_BY_NAME[n].high) for n in MU_NAMES}
    if design_envelope is not None:
        env["it_design_load"] = design_envelope
    env.update(context_envelopes or {})
    out: dict[str, ParameterEstimate] = {}
    it = _it_fit(sorted(inside, key=lambda x: x.start))
    design = se_design = None
    if isinstance(it, str):
        for n in ("it_design_load", "idle_fraction", "inlet_sensitivity"):
            out[n] = _judge(n, None, None, env[n], it)
    else:
        a, b, c, d_ = (float(v) for v in it.coef)
        h = 0.0 if it.t_mean is None else INLET_REFERENCE_C - it.t_mean
        load = a + b + (c + d_) * h
        if load <= 0:
            for n in ("it_design_load", "idle_fraction", "inlet_sensitivity"):
                out[n] = _judge(n, None, None, env[n], "the power line does not rise with utilisation")
        else:
            phi = (a + c * h) / load
            s = 100.0 * (c + d_) / load
            g_d = np.array([1.0, 1.0, h, h])
            g_phi = np.array([1.0, 0.0, h, 0.0]) / load - phi * g_d / load
            g_s = 100.0 * np.array([0.0, 0.0, 1.0, 1.0]) / load - s * g_d / load

            def se(g: np.ndarray) -> float:
                return math.sqrt(max(float(g @ it.cov @ g), 0.0))

            design, se_design = load, se(g_d)
            caveat = ""
            if it.t_mean is None and (
                it.t_window is None or abs(it.t_window - INLET_REFERENCE_C) > REFERENCE_NEAR_K
            ):
                at = (
                    "an unknown zone temperature"
                    if it.t_window is None
                    else f"the window's {it.t_window:.1f} C"
                )
                caveat = (
                    f"stated at {at}, not at {INLET_REFERENCE_C:g} C: no temperature spread to restate it"
                )
            out["it_design_load"] = _judge(
                "it_design_load", load, se_design, env["it_design_load"], caveat=caveat
            )
            out["idle_fraction"] = _judge(
                "idle_fraction", phi, se(g_phi), env["idle_fraction"], caveat=caveat
            )
            if it.t_mean is None:
                out["inlet_sensitivity"] = _judge(
                    "inlet_sensitivity", None, None, env["inlet_sensitivity"],
                    f"zone temperature spread < {MIN_ZONE_STD} K in the window (or not posted): no slope to fit",
                )  # fmt: skip
            else:
                out["inlet_sensitivity"] = _judge(
                    "inlet_sensitivity", s, se(g_s), env["inlet_sensitivity"],
                    f"restated at {INLET_REFERENCE_C:g} C from a window around {it.t_mean:.1f} C",
                    caveat=knee_unseen(it.t_max, "the window's"),
                )  # fmt: skip
    room = _room_fit(coil_in, *fan_heat)
    nuisance: dict[str, float] = {}
    n_int = 0
    if isinstance(room, str):
        out["airflow_per_it_kw"] = _judge("airflow_per_it_kw", None, None, env["airflow_per_it_kw"], room)
        out["thermal_capacity"] = _judge("thermal_capacity", None, None, env["thermal_capacity"], room)
    else:
        n_int = room.n
        m = float(room.coef[0])
        se_m = math.hypot(math.sqrt(max(float(room.cov[0, 0]), 0.0)), room.se_phi)
        nuisance = {
            "m_design_kg_s": m,
            "crac_fan_kw": fan_heat[0] * m,  # assumed (the specific fan heat), not fitted
            "crac_fan_metered_share": room.metered,  # intervals with the fan's heat measured instead
            "envelope_kw_per_k": float(room.coef[1]),
        }
        spread = m * room.coil_std
        if design is None or se_design is None:
            out["airflow_per_it_kw"] = _judge(
                "airflow_per_it_kw", None, None, env["airflow_per_it_kw"], "no design load to divide by"
            )
        elif spread < MIN_COIL_SPREAD_ANY * design or m <= 0:
            out["airflow_per_it_kw"] = _judge(
                "airflow_per_it_kw", None, None, env["airflow_per_it_kw"],
                f"the coil heat varies by {max(spread, 0.0):.2g} kW (std, < {100 * MIN_COIL_SPREAD_ANY:g} % of the design "
                "load): too little to separate the airflow scale",
            )  # fmt: skip
        else:
            r = m / design
            se_r = abs(r) * math.hypot(se_m / m, se_design / design)
            out["airflow_per_it_kw"] = _judge("airflow_per_it_kw", r, se_r, env["airflow_per_it_kw"])
        g_c = np.zeros(len(room.coef))
        g_c[2:] = 1.0 / 1000.0
        cap, se_cap = float(g_c @ room.coef), math.sqrt(max(float(g_c @ room.cov @ g_c), 0.0))
        if room.rate_std < MIN_RATE_K_PER_H:
            out["thermal_capacity"] = _judge(
                "thermal_capacity", None, None, env["thermal_capacity"],
                f"the zone temperature moves {room.rate_std:.2g} K/h (std): too little to see the storage",
            )  # fmt: skip
        else:
            out["thermal_capacity"] = _judge(
                "thermal_capacity", cap, se_cap, env["thermal_capacity"],
                caveat=CAPACITY_CAVEAT,
            )  # fmt: skip
    span = (max(x.start for x in inside) - min(x.start for x in inside)) if inside else 0.0
    return PlantContextEstimate(t_end, span, len(inside), n_int, [out[n] for n in MU_NAMES], nuisance)
