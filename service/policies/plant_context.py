"""The plant-context inputs a zone's policy reads (policy_artefact.plant_context), resolved per zone.

Order of preference, per input: the zone's online estimate (``service.telemetry.mu_vector``, stored on the
zone row) when its status is ``ok``; else the artefact's nominal plant at the zone's IT design load (the
estimate of that load when it is ``ok``, else the active spec's ``server_units`` x peak kW per unit). A
client's own reading of the input, sent with the observation, wins over both (``service.actions.inputs``).
The value is clipped into the trained range: the policy is not extrapolated, and an estimate outside that
range is flagged ``outside_envelope`` in the zone view.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from policy_artefact import Artefact
from policy_artefact.plant_context import clipped, nominal_value

SERVER_UNITS = "server_units"


@dataclass(frozen=True)
class ContextValue:
    """One plant-context input: the value served, where it came from and the unclipped value."""

    value: float
    source: str  # estimate | nominal
    raw: float


def _estimates(mu_vector: Mapping[str, Any] | None) -> dict[str, float]:
    """parameter -> estimate, for the parameters of a stored mu vector whose status is ``ok``."""
    out: dict[str, float] = {}
    for p in (mu_vector or {}).get("parameters", []):
        if p.get("status") == "ok" and p.get("estimate") is not None:
            out[str(p["name"])] = float(p["estimate"])
    return out


def design_load(
    art: Artefact, mu_vector: Mapping[str, Any] | None, active_mu: Mapping[str, float] | None
) -> float:
    """kW: the zone's IT design load as the service knows it (see the module docstring)."""
    est = _estimates(mu_vector)
    if "it_design_load" in est:
        return est["it_design_load"]
    peak = float((art.manifest.get("mu_estimator") or {}).get("peak_kw_per_unit", 1.0))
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
    entries = {o["name"]: o for o in art.manifest["observations"]}
    est = _estimates(mu_vector)
    out: dict[str, ContextValue] = {}
    for obs, parameter in art.plant_context.items():
        entry = entries[obs]
        if parameter in est:
            raw, source = est[parameter], "estimate"
        else:
            raw, source = nominal_value(entry, design_load(art, mu_vector, active_mu)), "nominal"
        out[obs] = ContextValue(clipped(entry, raw), source, raw)
    return out
