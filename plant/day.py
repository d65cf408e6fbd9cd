"""`python -m plant day`: one simulated day of every family under the classical PI controller.

A quick look at the plant: zone temperature against the SLA band, violations, PUE/WUE, HVAC energy and
water per family at the envelope midpoint (or a given spec), printed as a table.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from plant import make_env
from plant.controllers import PIController
from plant.spec import FAMILIES, get_family

COLUMNS = (
    ("family", "{:>6}"),
    ("objective", "{:>12}"),
    ("servers", "{:>7.0f}"),
    ("setpoint", "{:>8.1f}"),
    ("mean_T", "{:>7.2f}"),
    ("max_T", "{:>7.2f}"),
    ("viol_C", "{:>7.3f}"),
    ("viol_RH", "{:>7.3f}"),
    ("PUE", "{:>6.3f}"),
    ("WUE", "{:>6.3f}"),
    ("hvac_kWh", "{:>9.1f}"),
    ("water_L", "{:>9.1f}"),
)


def run_day(
    family: str,
    seed: int = 0,
    days: float = 1.0,
    mu: dict[str, float] | None = None,
    psi: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Run `days` of `family` under `PIController`; returns the row of the summary table."""
    fs = get_family(family)
    mu = mu or {v.name: 0.5 * (v.low + v.high) for v in fs.mu}
    psi = psi or {v.name: 0.5 * (v.low + v.high) for v in fs.psi}
    env = make_env(family, mu=mu, psi=psi, seed=seed, days=days)
    ctrl = PIController(family=fs)
    obs, _ = env.reset(seed=seed)
    temps: list[float] = []
    summary: dict[str, float] = {}
    done = False
    while not done:
        phys = dict(zip(fs.obs_names, fs.obs_to_physical(obs), strict=True))
        action = fs.physical_to_action(ctrl.act(phys, psi))
        obs, _, _, done, info = env.step(action)
        temps.append(info["zone_air_temperature"])
        summary = info.get("episode_summary", summary)
    return {
        "family": family,
        "objective": fs.objective,
        "servers": mu["server_units"],
        "setpoint": psi["temperature_setpoint"],
        "mean_T": float(np.mean(temps)),
        "max_T": float(np.max(temps)),
        "viol_C": summary["mean_temperature_violation"],
        "viol_RH": summary.get("mean_humidity_violation", 0.0),
        "PUE": summary["pue"],
        "WUE": summary["wue"],
        "hvac_kWh": summary["total_hvac_energy"],
        "water_L": summary["total_water"],
    }


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    widths = [_width(fmt) for _, fmt in COLUMNS]
    head = " ".join(f"{name:>{w}}" for (name, _), w in zip(COLUMNS, widths, strict=True))
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(" ".join(fmt.format(r[name]) for name, fmt in COLUMNS))
    return "\n".join(lines)


def _width(fmt: str) -> int:
    """The field width of a right-aligned column format such as `{:>7.2f}`."""
    m = re.search(r">(\d+)", fmt)
    if m is None:
        raise ValueError(f"column format {fmt!r}: expected a right-aligned width such as '{{:>7.2f}}'")
    return int(m.group(1))


def main(families: Iterable[str] = FAMILIES, seed: int = 0, days: float = 1.0) -> list[dict[str, Any]]:
    t0 = time.perf_counter()
    rows = []
    for f in families:
        rows.append(run_day(f, seed=seed, days=days))
        print(f"  family {f}: {days:g} simulated day(s) done", flush=True)
    print(f"\nPI controller, envelope midpoint, seed {seed} ({time.perf_counter() - t0:.1f} s wall)")
    print(format_table(rows))
    return rows
