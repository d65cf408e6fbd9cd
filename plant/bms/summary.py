"""Per-phase summary of an emulator run: the numbers before and after each event."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from plant.bms.emulator import CLOCK_FIX, RunResult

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
    """Mean and worst-step violation, the worst excursion below the band, MAE, energy-weighted PUE/WUE,
    override and fallback counts."""
    v = np.array([r["temperature_violation"] for r in rows])
    hv = np.array([r["humidity_violation"] for r in rows])
    below = np.array([max(0.0, r["band_low"] - r["zone_air_temperature"]) for r in rows])
    err = np.array([abs(r["zone_air_temperature"] - r["temperature_setpoint"]) for r in rows])
    it = sum(r["it_energy"] for r in rows)
    hvac = sum(r["hvac_energy"] for r in rows)
    water = sum(r["water"] for r in rows)
    return {
        "steps": len(rows),
        "violation_C": float(v.mean()),
        "max_violation_C": float(v.max()),
        "max_below_band_C": float(below.max()),
        "humidity_violation_RH": float(hv.mean()),
        "max_humidity_violation_RH": float(hv.max()),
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
    ("max_violation_C", "worst C", 7, "{:.3f}"),
    ("max_below_band_C", "below C", 7, "{:.3f}"),
    ("humidity_violation_RH", "viol RH", 7, "{:.2f}"),
    ("max_humidity_violation_RH", "wst RH", 6, "{:.2f}"),
    ("mae_C", "MAE C", 6, "{:.2f}"),
    ("pue", "PUE", 6, "{:.3f}"),
    ("wue", "WUE", 6, "{:.3f}"),
    ("safety_overrides", "ovr", 4, "{}"),
    ("policy_latency_h", "new pol h", 9, "{:.2f}"),
    ("policy_latency_wall_s", "wall s", 7, "{:.2f}"),
)


GLOSSARY = {  # column header -> what it means (printed under the table and in the HTML report)
    "mode": "dcopilot: the service regenerates the policy at once; retrain: the retraining baseline",
    "zone": "the zone id at the service",
    "phase": "the event that opened the phase (start: commissioning)",
    "days": "simulated days of the phase (a phase runs from one SLA change or server installation to the next)",
    "viol C": "mean over the phase's steps of the temperature violation max(0, T - T_high, T_low - T), C",
    "worst C": "the worst single step's temperature violation in the phase, C",
    "below C": "the worst single step's excursion below the band's lower edge max(0, T_low - T), C "
    "(overcooling: safe for the servers, wasted energy)",
    "viol RH": "mean humidity violation, %RH (0 where the family has no humidity SLA)",
    "wst RH": "the worst single step's humidity violation, %RH",
    "MAE C": "mean |zone air temperature - SLA setpoint|, C",
    "PUE": "(IT + HVAC energy) / IT energy over the phase",
    "WUE": "tower water / IT energy over the phase, L/kWh",
    "ovr": "steps where the service's safety layer changed the policy's setpoints or fell back",
    "new pol h": "simulated hours from the event until the service's new policy was in charge",
    "wall s": "wall-clock seconds from the event until the new policy was in charge",
}


def format_glossary() -> str:
    """The table's column glossary, one `header: meaning` line each."""
    width = max(len(h) for h in GLOSSARY)
    return "\n".join(f"  {h.ljust(width)}  {text}" for h, text in GLOSSARY.items())


def format_phases(rows: Sequence[dict[str, Any]]) -> str:
    """Fixed-width text table of `phases` rows (text columns left-aligned, numbers right-aligned)."""

    def cell(key: str, width: int, fmt: str, value: Any) -> str:
        text = "-" if value is None else fmt.format(value)[:width]
        return text.ljust(width) if key in ("mode", "zone", "days", "phase") else text.rjust(width)

    head = " ".join(cell(k, w, "{}", h) for k, h, w, _ in COLUMNS)
    lines = [head, "-" * len(head)]
    lines += [" ".join(cell(k, w, f, r.get(k)) for k, _, w, f in COLUMNS) for r in rows]
    return "\n".join(lines)


def clock_warning(result: RunResult) -> str | None:
    """A warning for the summary when the service served current readings as `stale` (the accelerated
    clock against a service on the wall clock), with the fix; None when it did not."""
    n = result.clock_stale_steps
    if not n:
        return None
    return (
        f"WARNING: the service served {n} of {len(result.rows)} steps from its fallback as `stale` although "
        f"the readings were current: {CLOCK_FIX}"
    )


def run_info(families: dict[str, Any], scenario: str, used: Collection[str]) -> dict[str, Any]:
    """What a report must say about its run: the UTC date, the scenario and the version and hash of each
    artefact of the families in `used` (from the service's `GET /v1/families`)."""
    return {
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "scenario": scenario,
        "artefacts": [
            {"family": f["family"], "version": f["artefact_version"], "hash": f["artefact_hash"][:12]}
            for f in families.get("families", [])
            if f["family"] in used
        ],
    }


def format_run_info(info: dict[str, Any]) -> str:
    """One line: date, scenario and the artefacts the service served."""
    arts = ", ".join(f"{a['family']} {a['version']} ({a['hash']})" for a in info["artefacts"]) or "none"
    return f"run {info['date']}, scenario {info['scenario']}; artefacts: {arts}"
