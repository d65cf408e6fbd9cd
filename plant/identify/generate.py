"""A BMS trend log from the plant: `days` of a scene under the fallback (or PI) controller with a documented
excitation.

The excitation is what a commissioning engineer would run for identification: a pseudo-random binary
sequence (random hold times) added to the controller's supply-air setpoint (+-`sat_prbs_c`, held
30 min..2 h) and the airflow switched between two levels (`airflow_levels`, held 1..4 h; a manual override
the fallback law is told about, so its airflow compensation sees the real airflow). The controller keeps
the zone in its band; the PRBS only makes the thermal response observable. The controller is the safety
net's fallback law (`plant.controllers.FallbackController`, stable on every variant) by default, or the
classical `PIController` (`controller="pi"`).

The CSV has BMS-like column names and mixed units (zone and outdoor temperature in F, IT power in W, fan
speed and utilisation in %), a few gaps, sensor noise and rounding, so the reader's conversion and gap
handling are exercised. Each row is stamped at the end of its 15-minute interval: temperatures are the
plant's end-of-interval readings, supply air, powers and utilisation the interval's values.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from plant.controllers import FallbackController, PIController
from plant.core import STEP_SECONDS, DCManager
from plant.scene import Scene
from plant.spec import get_family

EPOCH = datetime(2025, 1, 1, tzinfo=UTC)

# quantity -> (column, unit) of the generated log; the point map written beside it says the same.
COLUMNS: dict[str, tuple[str, str]] = {
    "zone_air_temperature": ("ZN1-RAT", "F"),
    "supply_air_temperature": ("CRAC1-SAT", "C"),
    "supply_air_temperature_setpoint": ("CRAC1-SAT-SP", "C"),
    "airflow": ("CRAC1-FAN-SPD", "%"),
    "it_power": ("UPS-IT-OUT", "W"),
    "workload_utilisation": ("DCIM-CPU-UTIL", "%"),
    "outdoor_dry_bulb": ("OAT", "F"),
    "outdoor_wet_bulb": ("OA-WB", "C"),
    "hvac_power": ("HVAC-TOTAL-KW", "kW"),
    "crac_fan_power": ("CRAC1-FAN-KW", "kW"),
}
# written only when the plant has a contained aisle (rack inlet != zone air)
RACK_INLET_COLUMN = ("rack_inlet_temperature", ("RACK-INLET-AVG", "F"))
TIMESTAMP_COLUMN = "Timestamp"


@dataclass(frozen=True)
class Excitation:
    sat_prbs_c: float = 0.75
    sat_hold_steps: tuple[int, int] = (2, 8)
    airflow_levels: tuple[float, float] = (0.7, 0.9)
    airflow_hold_steps: tuple[int, int] = (4, 16)


def prbs(rng: np.random.Generator, n: int, hold: tuple[int, int]) -> np.ndarray:
    """+-1 sequence of length n with hold times drawn uniformly from `hold` (steps)."""
    out = np.empty(n)
    i, level = 0, float(rng.choice([-1.0, 1.0]))
    while i < n:
        k = int(rng.integers(hold[0], hold[1] + 1))
        out[i : i + k] = level
        level = -level
        i += k
    return out


def simulate_log(
    family: str,
    scene: Scene,
    server_units: float,
    setpoint: float = 24.0,
    days: float = 14.0,
    seed: int = 0,
    start_day: int = 160,
    excitation: Excitation | None = Excitation(),
    controller: str = "fallback",
    site_days: float = 0.0,
) -> dict[str, np.ndarray]:
    """Run the plant; returns the true series (plant units) by quantity plus `time` (epoch s, row end).
    The first `site_days` days run without the excitation (the site's own controls)."""
    fs = get_family(family)
    sim = DCManager(fs, [{"server_units": server_units}], [{"temperature_setpoint": setpoint}], days=days,
                    scene=scene, start_day=start_day)  # fmt: skip
    rng = np.random.default_rng(seed)
    sim.reset_one(0, rng)
    n = sim.episode_steps
    if controller not in ("fallback", "pi"):
        raise ValueError(f"controller must be 'fallback' or 'pi', got {controller!r}")
    pi = PIController(family=fs)
    fb = FallbackController(fs)
    psi_arrays = {"temperature_setpoint": np.array([setpoint])}
    i_flow = fs.action_names.index("airflow_fraction")
    sat_x = prbs(rng, n, excitation.sat_hold_steps) if excitation else np.zeros(n)
    flow_x = prbs(rng, n, excitation.airflow_hold_steps) if excitation else np.zeros(n)
    psi = {"temperature_setpoint": setpoint}
    names = ("zone_air_temperature", "supply_air_temperature", "supply_air_temperature_setpoint", "airflow",
             "it_power", "workload_utilisation", "outdoor_dry_bulb", "outdoor_wet_bulb", "hvac_power",
             "crac_fan_power", "temperature_violation", "rack_inlet_temperature")  # fmt: skip
    rec: dict[str, list[float]] = {k: [] for k in (*names, "time")}
    for k in range(n):
        phys = sim.physical_obs()
        if controller == "pi":
            act = pi.act(dict(zip(fs.obs_names, phys[0], strict=True)), psi)
        else:
            act = dict(zip(fs.action_names, fb.act_batch(phys, psi_arrays)[0], strict=True))
        if excitation and k * STEP_SECONDS >= site_days * 86400.0:
            lo_f, hi_f = excitation.airflow_levels
            act["supply_air_temperature_setpoint"] += excitation.sat_prbs_c * sat_x[k]
            act["airflow_fraction"] = lo_f if flow_x[k] < 0 else hi_f
            if controller == "fallback" and fb.state is not None:
                fb.state.actions[..., i_flow] = act["airflow_fraction"]
        util = float(sim.schedule[0, sim.step_idx[0]])
        sim.set_actions(np.array([[act[a] for a in fs.action_names]]))
        m = sim.step()
        applied = dict(zip(fs.action_names, sim.applied_actions[0], strict=True))
        rec["time"].append(EPOCH.timestamp() + start_day * 86400.0 + (k + 1) * STEP_SECONDS)
        rec["supply_air_temperature_setpoint"].append(applied["supply_air_temperature_setpoint"])
        # a supervisory zone's own fan loop owns the fan: the BMS logs the airflow it achieved (interval mean)
        flow = m["achieved_airflow_fraction"][0] if sim.supervisory else applied["airflow_fraction"]
        rec["airflow"].append(float(flow))
        rec["workload_utilisation"].append(util)
        for q in ("supply_air_temperature", "it_power", "outdoor_dry_bulb", "outdoor_wet_bulb", "hvac_power",
                  "crac_fan_power", "temperature_violation", "rack_inlet_temperature"):  # fmt: skip
            rec[q].append(float(m[q][0]))
        # the zone sensor as the BMS reads it (lagged and noisy on variants with real sensors)
        rec["zone_air_temperature"].append(
            float(sim.physical_obs()[0][fs.obs_names.index("zone_air_temperature")])
        )
    out = {k: np.array(v) for k, v in rec.items()}
    if float(scene.room["rack_inlet_recirculation"]) >= 1.0:
        del out["rack_inlet_temperature"]  # no contained aisle: the servers breathe the zone air
    return out


def _to_unit(x: np.ndarray, unit: str) -> np.ndarray:
    return {"F": x * 9.0 / 5.0 + 32.0, "W": x * 1000.0, "%": x * 100.0}.get(unit, x)


def write_log(series: dict[str, np.ndarray], path: Path, seed: int = 0, gaps: int = 3,
              noise: bool = True) -> Path:  # fmt: skip
    """Write the CSV (BMS-like names and units, `gaps` outages of 1..3 h, sensor noise) and POINTS.yaml.
    The rack-inlet column is written when `series` has it (a contained aisle)."""
    columns = dict(COLUMNS)
    if "rack_inlet_temperature" in series:
        columns[RACK_INLET_COLUMN[0]] = RACK_INLET_COLUMN[1]
    rng = np.random.default_rng(seed + 1)
    n = series["time"].size
    drop = np.zeros(n, dtype=bool)
    for _ in range(gaps):
        a = int(rng.integers(0, n - 12))
        drop[a : a + int(rng.integers(4, 13))] = True
    blank = rng.random((n, len(columns))) < 0.005  # single missing cells
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([TIMESTAMP_COLUMN, *(c for c, _ in columns.values())])
        for i in range(n):
            if drop[i]:
                continue
            stamp = (EPOCH + timedelta(seconds=float(series["time"][i] - EPOCH.timestamp()))).isoformat()
            row: list[Any] = [stamp.replace("+00:00", "Z")]
            for j, (q, (_, unit)) in enumerate(columns.items()):
                x = float(series[q][i])
                if (
                    noise
                    and q != "supply_air_temperature_setpoint"
                    and ("temperature" in q or "outdoor" in q)
                ):
                    x += float(rng.normal(0.0, 0.03))
                elif noise and q in ("it_power", "hvac_power", "crac_fan_power"):
                    x *= 1.0 + float(rng.normal(0.0, 0.003))  # revenue-grade meter, 0.3 %
                v = float(_to_unit(np.array(x), unit))
                row.append("" if blank[i, j] else f"{v:.2f}" if unit != "W" else f"{round(v, -1):.0f}")
            w.writerow(row)
    points = {
        "timestamp": {"column": TIMESTAMP_COLUMN},
        "points": {q: {"column": c, "unit": u} for q, (c, u) in columns.items()},
    }
    path.with_suffix(".points.yaml").write_text(yaml.safe_dump(points, sort_keys=False))
    return path
