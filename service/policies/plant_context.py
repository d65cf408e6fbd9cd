"""The plant-context inputs a zone's policy reads (policy_artefact.plant_context), resolved per zone.

Order of preference, per input: the zone's online estimate (``service.telemetry.plant_context_estimate``,
stored on the zone row) when its status is ``ok``, or ``outside_envelope`` (a confident estimate beyond the trained range:
the policy reads the range's edge, the nearest plant it was trained on, and the zone view flags it; the
nominal mid-range value it read before put a training variant's zone, whose own 0.506 kg/s per kW is the
trained range's top, at half its airflow); an ``uncertain`` estimate blended with the nominal value by precision
(the estimate's error, at least `UNCERTAIN_REL_SD` of it, against the nominal's `NOMINAL_REL_SD`: a plant is
known to be unlike the nominal one by tens of percent, so a doubtful estimate still says more than none);
else the artefact's nominal plant at the zone's IT design load (the estimate of that load when it is
``ok`` or ``outside_envelope``, else the active spec's ``server_units`` x peak kW per unit). A
client's own reading of the input, sent with the observation, wins over both (``service.actions.inputs``).
The value is clipped into the trained range: the policy is not extrapolated, and an estimate outside that
range is flagged ``outside_envelope`` in the zone view.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from policy_artefact import Artefact
from policy_artefact.plant_context import NOMINAL_ABS_SD, clipped, nominal_value

SERVER_UNITS = "server_units"
# relative error of the nominal plant's value for an unknown site: the training plants span 0.65x-1.3x the
# nominal airflow per kW, real sites more
NOMINAL_REL_SD = 0.3
UNCERTAIN_REL_SD = 0.1  # floor of an uncertain estimate's relative error (a caveat's bias, ~10 %)


@dataclass(frozen=True)
class ContextValue:
    """One plant-context input: the value served, where it came from and the unclipped value."""

    value: float
    source: str  # estimate | edge (beyond the trained range) | blend (uncertain, with the nominal) | nominal
    raw: float


def _estimates(mu_vector: Mapping[str, Any] | None, status: str = "ok") -> dict[str, tuple[float, float]]:
    """parameter -> (estimate, stderr), for the parameters of a stored mu vector with that status."""
    out: dict[str, tuple[float, float]] = {}
    for p in (mu_vector or {}).get("parameters", []):
        if p.get("status") == status and p.get("estimate") is not None:
            out[str(p["name"])] = (float(p["estimate"]), float(p.get("stderr") or 0.0))
    return out


def blend(estimate: float, stderr: float, nominal: float, nominal_abs_sd: float = 0.0) -> float:
    """Precision-weighted mean of an uncertain estimate and the nominal value (see the module docstring);
    `nominal_abs_sd` floors the nominal's error where a relative one says nothing (a nominal 0 %/K)."""
    sd_e = max(abs(stderr), UNCERTAIN_REL_SD * abs(estimate), 1e-12)
    sd_n = max(NOMINAL_REL_SD * abs(nominal), nominal_abs_sd, 1e-12)
    w_e, w_n = 1.0 / sd_e**2, 1.0 / sd_n**2
    return (w_e * estimate + w_n * nominal) / (w_e + w_n)


def design_load(
    art: Artefact, est: Mapping[str, tuple[float, float]], active_mu: Mapping[str, float] | None
) -> float:
    """kW: the zone's IT design load as the service knows it (`est`: the ``ok`` and ``outside_envelope``
    estimates, the latter confident too: a plant of 48 kW has the nominal airflow per kW of 48 kW, not of
    the active spec's server count; see the module docstring)."""
    if "it_design_load" in est:
        return est["it_design_load"][0]
    peak = art.manifest.mu_estimator.peak_kw_per_unit if art.manifest.mu_estimator else 1.0
    if active_mu and SERVER_UNITS in active_mu:
        return float(active_mu[SERVER_UNITS]) * peak
    if SERVER_UNITS in art.mu_names:
        i = art.mu_names.index(SERVER_UNITS)
        return 0.5 * float(art.mu_low[i] + art.mu_high[i]) * peak
    raise ValueError(f"family {art.family!r}: no IT design load to state the plant context at")


def resolve(
    art: Artefact | None, mu_vector: Mapping[str, Any] | None, active_mu: Mapping[str, float] | None
) -> dict[str, ContextValue]:
    """observation name -> the value the zone's policy reads, for each plant-context input of `art`."""
    if art is None or not art.plant_context:
        return {}
    entries = {o.name: o for o in art.manifest.observations}
    est, doubtful = _estimates(mu_vector), _estimates(mu_vector, "uncertain")
    beyond = _estimates(mu_vector, "outside_envelope")
    out: dict[str, ContextValue] = {}
    for obs, parameter in art.plant_context.items():
        entry = entries[obs]
        if parameter in est:
            raw, source = est[parameter][0], "estimate"
        elif parameter in beyond:
            raw, source = beyond[parameter][0], "edge"
        else:
            raw, source = nominal_value(entry, design_load(art, {**beyond, **est}, active_mu)), "nominal"
            if parameter in doubtful:
                raw, source = blend(*doubtful[parameter], raw, NOMINAL_ABS_SD.get(parameter, 0.0)), "blend"
        out[obs] = ContextValue(clipped(entry, raw), source, raw)
    return out
