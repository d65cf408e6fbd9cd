"""The online mu estimator on the held-out plant variants: estimate vs truth per parameter, regenerations/day.

    PYTHONPATH=$PWD python scripts/eval_mu_online.py [--scenario held-out-variants] [--out reports/mu-online]

`--scenario training-variants` runs the same on family a's training variants (where the estimator may be
tuned; the held-out scenario only measures it).

Runs the scenario through a real service process with the BMS emulator (as `python -m plant demo
--no-baseline`), reads every zone's mu vector (GET /v1/zones/{id}) at the end of each simulated day, and
prints, per zone, the last day's estimate +- standard error [status] against the truth
(`plant.identify.parameters.mu_of_scene` of the zone's variant with the servers installed at that time), and
the telemetry-driven regenerations per simulated day. Writes the daily snapshots to OUT/mu_online.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator
from plant.bms.scenario import STEPS_PER_DAY, load_scenario
from plant.bms.service_process import ServiceProcess, emulator_env
from plant.identify.parameters import MU_NAMES, mu_of_scene
from plant.scene import load_scene
from plant.spec import get_family
from plant.variants import variant_scene

SHORT = {"it_design_load": "D kW", "airflow_per_it_kw": "m/D kg/s/kW", "thermal_capacity": "C MJ/K",
         "inlet_sensitivity": "s %/K", "idle_fraction": "idle"}  # fmt: skip


def truth(family: str, variant: str | None, units: float) -> dict[str, float]:
    scene = variant_scene(variant, family) if variant else load_scene(get_family(family).scene)
    return mu_of_scene(scene, units).as_dict()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="held-out-variants")
    ap.add_argument("--out", type=Path, default=Path("reports/mu-online"))
    ap.add_argument("--models", type=Path, default=Path("models"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    sc = load_scenario(args.scenario)
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    env, keys = emulator_env(f"sqlite:///{(args.out / 'dcopilot.db').resolve()}", args.models, "eval")
    snaps: list[dict[str, Any]] = []
    t0 = time.monotonic()
    with ServiceProcess(env, args.out / "service.log") as svc:
        client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
        emu: Emulator | None = None

        def on_step(done: int, total: int) -> None:
            if done % STEPS_PER_DAY or emu is None:
                return
            for run in emu.zones:
                z = client.get_zone(run.zone_id)
                specs = client._request("GET", f"/v1/zones/{run.zone_id}/specs?limit=200", "operator")
                regen = sum(1 for s in specs["specs"] if s["source"] == "telemetry")
                units = float(run.sim.mu[0]["server_units"])
                snaps.append({
                    "day": done // STEPS_PER_DAY, "zone": run.zone_id, "variant": run.spec.variant,
                    "family": run.spec.family, "server_units": units, "server_units_estimate": z["mu_estimate"],
                    "telemetry_regenerations": regen, "mu_vector": z["mu_vector"],
                    "truth": truth(run.spec.family, run.spec.variant, units),
                })  # fmt: skip

        emu = Emulator(sc, client, mode="dcopilot", restart_service=svc.restart, progress=on_step)
        emu.run()
        client.close()
    wall = time.monotonic() - t0
    (args.out / "mu_online.json").write_text(json.dumps(snaps, indent=1))
    last_day = max(s["day"] for s in snaps)
    print(
        f"scenario {sc.name}: {sc.days:g} days, {len(sc.zones)} zones, {wall:.0f} s wall; day {last_day} estimates"
    )
    print("| zone (variant) | " + " | ".join(SHORT[n] for n in MU_NAMES) + " | regenerations (per day) |")
    print("| --- " * (len(MU_NAMES) + 2) + "|")
    for z in sc.zones:
        rows = [s for s in snaps if s["zone"] == z.id]
        s = rows[-1]
        got = {p["name"]: p for p in (s["mu_vector"] or {}).get("parameters", [])}
        cells = []
        for n in MU_NAMES:
            p, t = got.get(n), s["truth"][n]
            if p is None or p["estimate"] is None:
                cells.append(f"n/i (truth {t:.3g})")
                continue
            x, se = p["estimate"], p["stderr"]
            err = f"{100 * (x - t) / t:+.0f} %" if abs(t) > 1e-9 else f"{x - t:+.2g}"
            flag = "" if p["status"] == "ok" else f" {p['status']}"
            cells.append(f"{x:.3g} ± {se:.2g} vs {t:.3g} ({err}){flag}")
        per_day = [
            b["telemetry_regenerations"] - a["telemetry_regenerations"]
            for a, b in zip([{"telemetry_regenerations": 0}, *rows], rows, strict=False)
        ]
        regen = f"{s['telemetry_regenerations']} ({', '.join(map(str, per_day))})"
        print(f"| {z.id} ({z.variant}) | " + " | ".join(cells) + f" | {regen} |")
    print("\nairflow per kW (m/D) over the daily estimates: error vs the truth, mean and worst, days read")
    for z in sc.zones:
        errs = []
        for s in (x for x in snaps if x["zone"] == z.id):
            p = {q["name"]: q for q in (s["mu_vector"] or {}).get("parameters", [])}.get("airflow_per_it_kw")
            t = s["truth"]["airflow_per_it_kw"]
            if p and p["estimate"] is not None:
                errs.append(100.0 * (p["estimate"] - t) / t)
        if errs:
            worst = max(errs, key=abs)
            print(f"  {z.id}: mean {sum(errs) / len(errs):+.1f} %, worst {worst:+.1f} % ({len(errs)} days)")
        else:
            print(f"  {z.id}: not read on any day")
    print("\nnot identifiable / flagged, last day:")
    for z in sc.zones:
        s = [x for x in snaps if x["zone"] == z.id][-1]
        for p in (s["mu_vector"] or {}).get("parameters", []):
            if p["status"] != "ok":
                print(f"  {z.id} {p['name']}: {p['status']}: {p['reason']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
