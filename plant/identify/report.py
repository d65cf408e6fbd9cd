"""Output of an identification: the printed mu table and the calibrated scene YAML."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from plant.identify.fit import Identification
from plant.identify.parameters import INLET_REFERENCE_C, MU_PARAMETERS, PlantMu
from plant.psychro import CP_AIR
from plant.scene import SCENE_DIR, Scene, parse_scene


def format_identification(ident: Identification, truth: PlantMu | None = None) -> str:
    """mu with its day-bootstrap spread and 90 % range, then the held-out free-run fit error."""
    head = f"{'parameter':<20} {'unit':>8} {'estimate':>10} {'+- (1 sd)':>10} {'90 % range':>21}"
    if truth is not None:
        head += f" {'truth':>10} {'error':>8}"
    lines = [head, "-" * len(head)]
    est, tru = ident.mu.as_dict(), truth.as_dict() if truth else {}
    for v in MU_PARAMETERS:
        x = est[v.name]
        if not ident.identified[v.name]:
            line = f"{v.name:<20} {v.unit:>8} {x:>10.4g} {'not identifiable':>32}"
        else:
            lo, hi = ident.interval[v.name]
            line = f"{v.name:<20} {v.unit:>8} {x:>10.4g} {ident.spread[v.name]:>10.3g} {f'[{lo:.4g}, {hi:.4g}]':>21}"
        if truth is not None:
            t = tru[v.name]
            err = f"{100 * (x - t) / t:+.1f}%" if abs(t) > 1e-9 else f"{x - t:+.3g}"
            line += f" {t:>10.4g} {err:>8}"
        if ident.is_extrapolated(v.name):
            line += "  extrapolated"
        lines.append(line)
    r = np.array(ident.holdout_rmse)
    lines.append("")
    lines.append(
        f"24-h free-run zone-temperature RMSE on {r.size} held-out day(s) {ident.holdout_days}: "
        f"mean {r.mean():.3f} C, worst {r.max():.3f} C; IT power model RMSE {ident.it_rmse_kw:.2f} kW"
    )
    room = ident.room
    lines.append(
        f"room (nuisance): design airflow {room.m_design:.2f} kg/s, mass {room.c_mass / 1000:.1f} MJ/K, "
        f"mass-air conductance {room.k_mass:.1f} kW/K, envelope {room.g_env:.2f} kW/K, fan {room.fan_kw:.1f} kW"
    )
    lines += [f"note: {n}" for n in ident.notes]
    lines += quality_lines(ident)
    return "\n".join(lines)


def quality_lines(ident: Identification) -> list[str]:
    """The fit-quality section: extrapolated parameters, bounds, correlations, residual per mode."""
    out = ["", "fit quality:"]
    for e in ident.extrapolated:
        out.append(f"  extrapolated: {e.parameter} ({e.quantity} logged {e.low:.4g}..{e.high:.4g}): {e.why}")
    if not ident.extrapolated:
        out.append("  extrapolated: none (the data reach where every parameter is stated)")
    for b in ident.on_bound:
        out.append(f"  on a bound: {b.name} = {b.value:.4g} at its {b.side} search bound {b.bound:.4g} "
                   "(not pinned down by the data)")  # fmt: skip
    if not ident.on_bound:
        out.append("  on a bound: none")
    for x, y, c in ident.correlated:
        out.append(f"  correlation {x} / {y}: {c:+.2f}")
    for m in ident.modes:
        out.append(f"  free-run RMSE on {m.mode} days ({len(m.days)}): mean {m.rmse_mean:.3f} C, "
                   f"worst {m.rmse_worst:.3f} C")  # fmt: skip
    if math.isfinite(ident.design_load_logged):
        out.append(f"  design load on the logged-range line (u = 1, warmest logged inlet): "
                   f"{ident.design_load_logged:.1f} kW; fan design power: {ident.fan_source}")  # fmt: skip
    return out


def provenance(ident: Identification, template: str, source: str) -> dict[str, Any]:
    """The calibrated scene's ``identification`` section (read back by `read_provenance`)."""
    return {
        "source": Path(source).name,
        "template": template,
        "mu": {k: round(v, 6) for k, v in ident.mu.as_dict().items()},
        "design_load_logged_kw": round(ident.design_load_logged, 4),
        "fan_design_power_from": ident.fan_source,
        "rack_inlet_recirculation": None if ident.recirculation is None else round(ident.recirculation, 4),
        "extrapolated": [e.as_dict() for e in ident.extrapolated],
        "on_bound": [
            {"name": b.name, "value": round(b.value, 6), "bound": round(b.bound, 6), "side": b.side}
            for b in ident.on_bound
        ],
    }


def _set(node: dict[str, Any], key: str, value: float) -> None:
    node[key] = {"value": float(round(value, 6)), "unit": node[key]["unit"]}


def calibrated_doc(ident: Identification, template: str, source: str) -> dict[str, Any]:
    """The template scene's YAML document with the identified parameters written in."""
    doc = yaml.safe_load((SCENE_DIR / f"{template}.yaml").read_text())
    room = doc["building"]["rooms"][0]
    rack, acu = room["racks"][0], room["acus"][0]
    peak = float(rack["server_peak_power"]["value"])
    count = float(rack["count"]["value"])
    mu, r = ident.mu, ident.room
    a, b, c, d, knee = ident.it_theta
    if math.isfinite(knee) and a + b > 0:
        # the fitted IT model itself, P = (a + b u)(1 + s max(0, T_in - knee)): the logged-range line, so
        # the site artefact trains on the power the servers draw where the site runs (mu, stated at 25 C,
        # may be an extrapolation of it: see ident.extrapolated)
        _set(rack, "servers_per_rack", (a + b) / (peak * count))
        _set(rack, "server_idle_power", min(max(a / (a + b), 0.0), 0.95) * peak)
        slope = (c + d) / (a + b)
        if slope > 5e-4:
            rack["inlet_sensitivity"] = {"value": round(min(slope, 0.2), 6), "unit": "1/K"}
            rack["inlet_reference_temperature"] = {"value": round(min(max(knee, 0.0), 40.0), 4), "unit": "C"}
    else:
        _set(rack, "servers_per_rack", mu.it_design_load / (peak * count))
        if math.isfinite(mu.idle_fraction):
            _set(rack, "server_idle_power", max(mu.idle_fraction, 0.0) * peak)
        if math.isfinite(mu.inlet_sensitivity) and mu.inlet_sensitivity > 0.05:
            # the scene's leakage model, anchored at the reference inlet where mu is stated
            rack["inlet_sensitivity"] = {"value": round(mu.inlet_sensitivity / 100.0, 6), "unit": "1/K"}
            rack["inlet_reference_temperature"] = {"value": INLET_REFERENCE_C, "unit": "C"}
    if ident.recirculation is not None and ident.recirculation < 1.0:
        room["rack_inlet_recirculation"] = {"value": round(ident.recirculation, 6), "unit": "1"}
    _set(acu, "design_airflow", r.m_design)
    _set(acu, "design_fan_power", max(r.fan_kw, 0.1))
    _set(room, "mass_heat_capacity", r.c_mass / 1000.0)
    _set(room, "mass_air_conductance", r.k_mass)
    m_oa = float(room["outdoor_air_flow"]["value"])
    _set(room, "envelope_ua", max(0.0, r.g_env - m_oa * CP_AIR))
    doc["building"]["name"] = f"{doc['building'].get('name', template)} (calibrated from {Path(source).name})"
    doc["identification"] = provenance(ident, template, source)
    return doc


def write_scene(ident: Identification, template: str, source: str, out: Path) -> Scene:
    """Write the calibrated scene (validated by the scene loader first) and return it."""
    doc = calibrated_doc(ident, template, source)
    scene = parse_scene(doc, str(out))
    header = (
        f"# Calibrated by `python -m plant identify` from {Path(source).name}; template scene {template}.\n"
        "# mu: " + ", ".join(f"{k}={v:.4g}" for k, v in ident.mu.as_dict().items()) + "\n"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header + yaml.safe_dump(doc, sort_keys=False))
    return scene
