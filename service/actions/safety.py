"""The serving-time safety layer: observation checks, SLA violation, actuator clamps and rate limits."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from policy_artefact import Artefact
from service.errors import InvalidInputError
from service.units import fahrenheit_hint

FALLBACK_REASONS = ("missing", "non_finite", "out_of_range", "stale", "sla_violation", "no_policy")


@dataclass
class ObservationCheck:
    vector: np.ndarray  # manifest order; unusable readings hold the bound mid-point
    usable: dict[str, float]
    problems: list[tuple[str, str, str]] = field(default_factory=list)  # (reason, field, message)


def check_observation(art: Artefact, observation: Mapping[str, float | None]) -> ObservationCheck:
    """Unknown names raise (a contract error); missing / non-finite / out-of-range readings are listed."""
    unknown = sorted(set(observation) - set(art.obs_names))
    if unknown:
        raise InvalidInputError(
            f"observation has unknown name(s) {unknown}; family {art.family!r} observes {art.obs_names}",
            f"observation.{unknown[0]}",
        )
    vec = 0.5 * (art.obs_low + art.obs_high)
    out = ObservationCheck(vec, {})
    units = art.manifest["observations"]
    for i, name in enumerate(art.obs_names):
        x = observation.get(name)
        lo, hi, unit = art.obs_low[i], art.obs_high[i], units[i]["unit"]
        where = f"observation.{name}"
        rng = f"[{lo:g}, {hi:g}] {unit}"
        if x is None:
            out.problems.append(("missing", where, f"{where} is missing; send a number in {rng}"))
        elif not math.isfinite(x):
            out.problems.append(("non_finite", where, f"{where}={x} must be a finite number in {rng}"))
        elif not lo <= x <= hi:
            hint = fahrenheit_hint(name, x, unit, lo, hi)
            out.problems.append(
                ("out_of_range", where, f"{where}={x:g} is outside the plausible range {rng}{hint}")
            )
        else:
            vec[i] = x
            out.usable[name] = float(x)
    return out


def sla_violation(
    art: Artefact, obs: Mapping[str, float], psi: Mapping[str, float]
) -> tuple[float | None, float | None]:
    """(C, %RH) outside the SLA bands; None where the reading or the band is absent."""
    sla = art.manifest.get("sla", {})
    t_v = h_v = None
    t, sp = obs.get("zone_air_temperature"), psi.get("temperature_setpoint")
    if t is not None and sp is not None and "temperature_band" in sla:
        t_v = max(0.0, abs(t - sp) - float(sla["temperature_band"]))
    rh, rh_sp = obs.get("zone_relative_humidity"), psi.get("humidity_setpoint")
    if rh is not None and rh_sp is not None and "humidity_band" in sla:
        h_v = max(0.0, abs(rh - rh_sp) - float(sla["humidity_band"]))
    return t_v, h_v


def clamp_and_limit(
    art: Artefact, requested: np.ndarray, previous: np.ndarray | None, max_step: np.ndarray | None
) -> tuple[np.ndarray, list[dict[str, float | str]]]:
    """Clamp to actuator bounds, then limit the change from ``previous`` to ``max_step`` per action."""
    overrides: list[dict[str, float | str]] = []
    out = np.clip(requested, art.act_low, art.act_high)
    for i in np.flatnonzero(out != requested):
        overrides.append(_ov(art, i, "clamp", requested[i], out[i]))
    if previous is not None and max_step is not None:
        limited = np.clip(out, previous - max_step, previous + max_step)
        for i in np.flatnonzero(np.abs(limited - out) > 1e-9):
            overrides.append(_ov(art, i, "rate_limit", out[i], limited[i]))
        out = limited
    return out, overrides


def _ov(art: Artefact, i: int, kind: str, requested: float, applied: float) -> dict[str, float | str]:
    return {
        "action": art.action_names[i],
        "kind": kind,
        "requested": float(requested),
        "applied": float(applied),
    }
