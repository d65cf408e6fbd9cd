"""Trace the safety layer's decision on every step of one plant variant, through a real service.

`python -m plant safety-eval` reports shares; this prints, per control step and zone, the zone temperature
against its setpoint, who served (p: policy, f: fallback), the fallback reasons and the policy overrides
(envelope / rate limit / clamp) and the served setpoints, so a hand-off pattern can be read step by step.
It runs safety-eval's own policy-mode loop (`plant.safety_eval.run_service`: server units x setpoint
diagonal, Tampa summer from day 180), measured from the first step.

    PYTHONPATH=$PWD python scripts/trace_safety.py --variant z1-combined --days 2 [--family d] [--models models]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import plant.safety_eval as se
from plant.bms.client import ServiceClient
from plant.bms.service_process import ServiceProcess, emulator_env


def _line(zone_t: float, setpoint: float, resp: dict, served: list[float]) -> str:
    safety = resp.get("safety", {})
    tags = list(safety.get("fallback_reasons", []))
    tags += [f"{o['kind']}:{o['action']}" for o in safety.get("overrides", [])]
    return f"{zone_t:6.2f}/{setpoint:4.1f} {resp['mode'][0]} {','.join(tags)[:40]:40s} " + " ".join(
        f"{x:6.2f}" for x in served
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", required=True, help="a plant variant or nominal-zone1 / nominal-zone2")
    ap.add_argument("--family", default=None, help="run the plant on this family (e.g. d); default its first")
    ap.add_argument("--days", type=float, default=2.0)
    ap.add_argument("--models", type=Path, default=Path("models"))
    ap.add_argument("--every", type=int, default=1, help="print every n-th step")
    args = ap.parse_args()
    case = se.cases([args.variant], args.family)[0]

    def show(k: int, sim: Any, obs: np.ndarray, responses: list[dict[str, Any]]) -> None:
        fs = sim.spec
        if k == 0:
            print(
                f"{case.name} (family {case.family}); per zone: zone C/setpoint, p|f, reasons, "
                f"{[*fs.action_names, 'loop_setpoint']}"
            )
        if k % args.every:
            return
        zone = fs.obs_names.index("zone_air_temperature")
        # a supervisory zone's answer has no airflow (nan here) and the site loop's setpoint instead
        names = [*fs.action_names, "loop_setpoint"]
        cols = [
            _line(
                float(obs[i, zone]),
                sim.psi[i]["temperature_setpoint"],
                r,
                [r["setpoints"].get(n, float("nan")) for n in names],
            )
            for i, r in enumerate(responses)
        ]
        load = ""
        if "workload_next" in fs.obs_names:  # the utilisation read now and the coming step's (forecast)
            u, n = (fs.obs_names.index(x) for x in ("workload_utilisation", "workload_next"))
            load = f"u {obs[0, u]:.2f}->{obs[0, n]:.2f} "
        print(f"{k:4d} {load}" + " | ".join(cols), flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        no_regen = {"DCOPILOT_TELEMETRY_AUTO_REGENERATE": "false"}
        env, keys = emulator_env(f"sqlite:///{Path(tmp) / 'trace.db'}", args.models, "trace", no_regen)
        with ServiceProcess(env, Path(tmp) / "service.log") as svc:
            client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
            try:
                se.run_service(case, client, "policy", args.days, settle_steps=0, on_step=show)
            finally:
                client.close()


if __name__ == "__main__":
    main()
