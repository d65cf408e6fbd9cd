"""The server-unit estimate: the zone's installed server units (the artefact's mu) from IT power telemetry,
and the decision it drives, whether the zone's policy is regenerated (`decide`). The only regeneration
trigger; the rest of the identified plant (:mod:`service.telemetry.plant_context_estimate`) is shown and fed
to the policy as plant-context inputs, never regenerates.

Real servers do not follow the artefact's power model exactly: a site may have no idle floor (power nearly
proportional to utilisation) and power that rises with the inlet (zone air) temperature. A ratio of power to
the modelled per-unit power then swings with the utilisation (98..144 around a true 120 was measured). This
estimate instead fits, over a window of stored buckets, the power line (:mod:`service.telemetry.power_line`)

    P_IT = a + b u + c (T_zone - mean T_zone)          (weighted least squares on bucket means)

and reports the design load D = a + b (the power at full utilisation at the window's inlet temperature), so
the idle floor and the inlet slope are identified rather than assumed. ``server_units = D / peak kW per unit``
(the artefact's ``mu_estimator.peak_kw_per_unit``), which is exact for plants that do follow the model.

Confidence: the standard error of D from the fit's residuals, inflated for serially correlated buckets (one
independent bucket per `power_line.INDEPENDENT_S` of sample time). Windows: three nested windows ending now
(1/24, 1/4 and all of ``DCOPILOT_MU_WINDOW_MINUTES``); the estimate is the longest window that agrees with
every shorter one, so a stationary plant gets the long, quiet window. A real change (servers installed) scales
the whole line: the last hour's power against the line of the window before it (one parameter) reports it
within an hour, where the nested windows alone need hours of new data. Without enough utilisation spread in
any window, the artefact's ratio model is used and the status says so. A site artefact's power model is
its identified IT model; where the trend log never reached low utilisation its idle floor is marked
extrapolated (``mu_estimator.extrapolated``) and the ratio model then uses only buckets inside the logged
utilisation range (`UTILISATION_MARGIN` either side), so it never regenerates on the extrapolated floor.
Pure numpy: the service imports
neither plant nor offline.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from policy_artefact.manifest import MuEstimator
from service.telemetry.power_line import MIN_BUCKETS, Bucket, PowerLine, fit_power_line, n_eff

WINDOW_FRACTIONS = (1.0 / 24.0, 0.25, 1.0)
AGREE_Z = 3.0
# the rescale check: the newest buckets (all within the last hour) against the line of the window before
RECENT_BUCKETS = 3
RECENT_S = 3600.0
# The ratio model cannot see its own misfit (a proportional plant at night reads ~65 % of its size), so a
# change it reports must persist a whole day before it regenerates; by then the regression usually has it.
RATIO_SUSTAIN_S = 86400.0
# a bucket counts for the ratio model of a site whose idle floor is extrapolated when its mean utilisation
# lies within the logged range widened by this
UTILISATION_MARGIN = 0.05


class PowerModel:
    """The artefact's per-unit server power model (``mu_estimator`` section, ``kind: linear_power``)."""

    def __init__(
        self,
        idle_kw_per_unit: float,
        peak_kw_per_unit: float,
        logged_utilisation: tuple[float, float] | None = None,
    ) -> None:
        self.idle, self.peak = float(idle_kw_per_unit), float(peak_kw_per_unit)
        self.delta = self.peak - self.idle
        # the utilisation range the idle floor rests on when it is an extrapolation (None: trusted)
        self.logged_utilisation = logged_utilisation

    @classmethod
    def from_manifest(cls, section: MuEstimator | None) -> PowerModel | None:
        if section is None or section.kind != "linear_power":
            return None
        return cls(section.idle_kw_per_unit, section.peak_kw_per_unit, section.logged_utilisation())

    def in_logged_range(self, utilisation: float) -> bool:
        """Whether the model's ratio may be used at this mean utilisation."""
        if self.logged_utilisation is None:
            return True
        lo, hi = self.logged_utilisation
        return lo - UTILISATION_MARGIN <= utilisation <= hi + UTILISATION_MARGIN

    def per_unit_kw(self, utilisation: float) -> float:
        return self.idle + self.delta * utilisation


@dataclass(frozen=True)
class ServerUnitEstimate:
    """Installed server units with a standard error; `method` says how it was obtained."""

    server_units: float
    stderr: float
    method: str  # "regression" (idle floor and inlet slope fitted) or "ratio" (the artefact's model)
    window_s: float
    n_buckets: int
    idle_fraction: float | None  # a / (a + b) of the fit


def fit_line(b: list[Bucket]) -> PowerLine | None:
    """The power line ``P = a + b u [+ c (T - t_mean)]`` of a window of buckets (None: not fittable)."""
    line = fit_power_line(b, utilisation_slope=False)
    return None if isinstance(line, str) else line


def _var_design(line: PowerLine) -> float:
    """Variance of the design load a + b, kW^2 (serial correlation included)."""
    g = np.zeros(len(line.coef))
    g[:2] = 1.0
    return max(float(g @ line.cov @ g), 0.0)


def _regression(b: list[Bucket], peak: float) -> ServerUnitEstimate | None:
    line = fit_line(b)
    if line is None:
        return None
    design = float(line.coef[0] + line.coef[1])
    if design <= 0:
        return None
    return ServerUnitEstimate(
        server_units=design / peak,
        stderr=math.sqrt(_var_design(line)) / peak,
        method="regression",
        window_s=line.span,
        n_buckets=line.n,
        idle_fraction=float(line.coef[0] / design),
    )


def _predict(line: PowerLine, x: Bucket) -> float | None:
    """The line's power for one bucket's mean utilisation (and zone temperature), kW."""
    u = x.utilisation_sum / x.n
    p = float(line.coef[0] + line.coef[1] * u)
    if line.t_mean is not None:
        if x.zone_temperature_sum is None:
            return None
        p += float(line.coef[2]) * (x.zone_temperature_sum / x.n - line.t_mean)
    return p


def _rescaled(inside: list[Bucket], t_end: float, peak: float) -> ServerUnitEstimate | None:
    """Servers installed or removed scale the site's whole power line (idle floor, slope and inlet term
    alike): the newest `RECENT_BUCKETS` buckets' power against the line fitted on the window before them
    gives that scale, one parameter, so three samples suffice where a fresh three-parameter fit needs many
    hours. Returns the rescaled estimate only when they disagree with the line; else None."""
    recent = inside[-RECENT_BUCKETS:]
    if len(recent) < RECENT_BUCKETS or recent[0].start < t_end - RECENT_S:
        return None
    ref = fit_line([x for x in inside if x.start < recent[0].start])
    if ref is None:
        return None
    maybe = [_predict(ref, x) for x in recent]
    pred = [q for q in maybe if q is not None and q > 0]
    if len(pred) < len(recent):
        return None
    k = sum(x.it_power_sum for x in recent) / sum(x.n * q for x, q in zip(recent, pred, strict=True))
    design = float(ref.coef[0] + ref.coef[1])
    if design <= 0:
        return None
    # the newest buckets count as one independent bucket (they are serially correlated), so the scale's
    # error is the line's relative residual of one bucket
    se_k = math.sqrt(max(ref.s2, 0.0)) / (sum(pred) / len(pred))
    se = math.hypot(k * math.sqrt(_var_design(ref)), design * se_k) / peak
    if abs(k - 1.0) * design / peak <= AGREE_Z * se + 1.0:
        return None
    span = max(x.start for x in recent) - min(x.start for x in recent)
    idle = float(ref.coef[0] / design)
    return ServerUnitEstimate(k * design / peak, se, "regression", span, len(recent), idle)


def _ratio(b: list[Bucket], model: PowerModel) -> ServerUnitEstimate | None:
    """The artefact's model: sum of power over sum of modelled per-unit power (needs MIN_BUCKETS too), over
    the buckets inside the range the model rests on."""
    used = [
        x for x in b if x.per_unit_power_sum > 0 and model.in_logged_range(x.utilisation_sum / max(x.n, 1))
    ]
    if len(used) < MIN_BUCKETS:
        return None
    ratios = np.array([x.it_power_sum / x.per_unit_power_sum for x in used])
    est = sum(x.it_power_sum for x in used) / sum(x.per_unit_power_sum for x in used)
    span = max(x.start for x in used) - min(x.start for x in used)
    se = float(np.std(ratios) / math.sqrt(n_eff(len(used), span)))
    return ServerUnitEstimate(est, se, "ratio", span, len(used), None)


def estimate(
    buckets: Iterable[Bucket], t_end: float, window_s: float, model: PowerModel
) -> ServerUnitEstimate | None:
    """The estimate at `t_end` from the buckets starting in [t_end - window, t_end) (None: no data)."""
    inside = sorted(
        (x for x in buckets if t_end - window_s <= x.start < t_end and x.n > 0), key=lambda x: x.start
    )
    if not inside:
        return None
    changed = _rescaled(inside, t_end, model.peak)
    if changed is not None:
        return changed
    fits: list[ServerUnitEstimate] = []
    for frac in WINDOW_FRACTIONS:
        sel = [x for x in inside if x.start >= t_end - frac * window_s]
        e = _regression(sel, model.peak)
        if e is not None:
            fits.append(e)
    best: ServerUnitEstimate | None = None
    for i, e in enumerate(fits):
        # a longer window must agree with every shorter one and be at least as sure (a change inside it
        # shows up as a misfit that inflates its error)
        if all(abs(e.server_units - f.server_units) <= AGREE_Z * math.hypot(e.stderr, f.stderr) + 1.0
               and e.stderr <= 1.5 * f.stderr + 0.05 for f in fits[:i]):  # fmt: skip
            best = e
        else:
            break
    return best if best is not None else _ratio(inside, model)


@dataclass(frozen=True)
class RegenerationPolicy:
    """When an estimate may replace the active mu (settings ``mu_*``)."""

    threshold: float  # server units
    z: float  # standard errors
    sustain_s: float
    dwell_s: float


@dataclass(frozen=True)
class RegenerationDecision:
    """What `decide` concluded: the status shown, since when a change is pending, and the server units to
    regenerate the policy with now (None: no regeneration)."""

    status: str  # ok | uncertain | outside_envelope | ratio_model
    pending_since: float | None
    regenerate_to: float | None  # the new server_units, or None


def decide(
    est: ServerUnitEstimate,
    active: float,
    low: float,
    high: float,
    t: float,
    pending_since: float | None,
    last_regenerated: float | None,
    policy: RegenerationPolicy,
) -> RegenerationDecision:
    """Hysteresis and dwell: regenerate only for a change beyond max(threshold, z x stderr) that lasted
    `sustain_s` (a day for the ratio model) and came at least `dwell_s` after the previous telemetry
    regeneration. An estimate outside
    the trained envelope is flagged ``outside_envelope`` and, if sustained, used only as the envelope edge."""
    x = est.server_units
    outside = x < low - policy.threshold or x > high + policy.threshold
    status = "outside_envelope" if outside else ("ratio_model" if est.method == "ratio" else "ok")
    target = min(max(x, low), high)
    margin = max(policy.threshold, policy.z * est.stderr)
    if abs(target - active) <= margin:
        if status == "ok" and abs(x - active) > policy.threshold:
            status = "uncertain"  # a difference the estimate is not sure of
        return RegenerationDecision(status, None, None)
    since = t if pending_since is None else pending_since
    dwell_ok = last_regenerated is None or t - last_regenerated >= policy.dwell_s
    sustain = policy.sustain_s if est.method == "regression" else max(policy.sustain_s, RATIO_SUSTAIN_S)
    if t - since >= sustain and dwell_ok:
        return RegenerationDecision(status, None, target)
    return RegenerationDecision(status, since, None)
