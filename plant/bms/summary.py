"""Per-phase summary of an emulator run: the numbers before and after each event."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from plant.bms.emulator import RunResult

PHASE_EVENTS = ("sla_change", "server_installation")


def phases(result: RunResult) -> list[dict[str, Any]]:
    """One row per (zone, phase); a phase runs from one SLA change / server installation to the next."""
    out = []
    by_zone: dict[str, list[dict[str, Any]]] = {}
    for r in result.rows:
        by_zone.setdefault(r["zone"], []).append(r)
    for zone, rows in by_zone.items():
        zone_events = [
            rec
            for rec in result.events
            if rec.event.type in PHASE_EVENTS and rec.event.zone == rows[0]["scenario_zone"]
        ]
        cuts = [0, *[rec.event.step for rec in zone_events], result.scenario.steps]
        labels = ["start", *[rec.event.label() for rec in zone_events]]
        for i, label in enumerate(labels):
            seg = [r for r in rows if cuts[i] <= r["step"] < cuts[i + 1]]
            if not seg:
                continue
            rec = zone_events[i - 1] if i else None
            out.append({"mode": result.mode, "zone": zone, "family": seg[0]["family"], "phase": label,
                        "days": f"{cuts[i] / 96:g}-{cuts[i + 1] / 96:g}",
                        **aggregate(seg),
                        "policy_latency_h": None if rec is None else rec.sim_latency_h,
                        "policy_latency_wall_s": None if rec is None else rec.wall_latency_s})  # fmt: skip
    return out


def aggregate(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Mean violation and MAE, energy-weighted PUE/WUE, override and fallback counts."""
    v = np.array([r["temperature_violation"] for r in rows])
    hv = np.array([r["humidity_violation"] for r in rows])
    err = np.array([abs(r["zone_air_temperature"] - r["temperature_setpoint"]) for r in rows])
    it = sum(r["it_energy"] for r in rows)
    hvac = sum(r["hvac_energy"] for r in rows)
    water = sum(r["water"] for r in rows)
    return {
        "steps": len(rows),
        "violation_C": float(v.mean()),
        "max_violation_C": float(v.max()),
        "humidity_violation_RH": float(hv.mean()),
        "mae_C": float(err.mean()),
        "pue": (it + hvac) / max(it, 1e-9),
        "wue": water / max(it, 1e-9),
        "hvac_kWh": hvac,
        "water_L": water,
        "safety_overrides": int(sum(r["safety_acted"] for r in rows)),
        "fallback_steps": int(sum(r["fallback"] for r in rows)),
    }


COLUMNS = (  # key, header, width, format
    ("mode", "mode", 8, "{}"),
    ("zone", "zone", 20, "{}"),
    ("days", "days", 7, "{}"),
    ("phase", "phase", 30, "{}"),
    ("violation_C", "viol C", 7, "{:.3f}"),
    ("humidity_violation_RH", "viol RH", 7, "{:.2f}"),
    ("mae_C", "MAE C", 6, "{:.2f}"),
    ("pue", "PUE", 6, "{:.3f}"),
    ("wue", "WUE", 6, "{:.3f}"),
    ("safety_overrides", "ovr", 4, "{}"),
    ("policy_latency_h", "new pol h", 9, "{:.2f}"),
    ("policy_latency_wall_s", "wall s", 7, "{:.2f}"),
)


def format_phases(rows: Sequence[dict[str, Any]]) -> str:
    """Fixed-width text table of `phases` rows (text columns left-aligned, numbers right-aligned)."""

    def cell(key: str, width: int, fmt: str, value: Any) -> str:
        text = "-" if value is None else fmt.format(value)[:width]
        return text.ljust(width) if key in ("mode", "zone", "days", "phase") else text.rjust(width)

    head = " ".join(cell(k, w, "{}", h) for k, h, w, _ in COLUMNS)
    lines = [head, "-" * len(head)]
    lines += [" ".join(cell(k, w, f, r.get(k)) for k, _, w, f in COLUMNS) for r in rows]
    return "\n".join(lines)
