"""Trace the safety layer's decision on every step of one plant variant, through a real service.

`python -m plant safety-eval` reports shares; this prints, per control step and zone, the zone temperature
against its setpoint, who served (p: policy, f: fallback), the fallback reasons and the policy overrides
(envelope / rate limit / clamp) and the served setpoints, so a hand-off pattern can be read step by step.
Same zones as safety-eval's policy mode (server units x setpoint diagonal), Tampa summer from day 180.

    PYTHONPATH=$PWD python scripts/trace_safety.py --variant z1-combined --days 2 [--models models]
"""

from __future__ import annotations

import argparse
import secrets
import tempfile
from datetime import timedelta
from pathlib import Path

import numpy as np

import plant.safety_eval as se
from plant.bms.client import ServiceClient
from plant.bms.service_process import ServiceProcess


def _line(zone_t: float, setpoint: float, resp: dict, served: np.ndarray) -> str:
    safety = resp.get("safety", {})
    tags = list(safety.get("fallback_reasons", []))
    tags += [f"{o['kind']}:{o['action']}" for o in safety.get("overrides", [])]
    return f"{zone_t:6.2f}/{setpoint:4.1f} {resp['mode'][0]} {','.join(tags)[:40]:40s} " + " ".join(
        f"{x:6.2f}" for x in served
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", required=True, help="a plant variant or nominal-zone1 / nominal-zone2")
    ap.add_argument("--days", type=float, default=2.0)
    ap.add_argument("--models", type=Path, default=Path("models"))
    ap.add_argument("--every", type=int, default=1, help="print every n-th step")
    args = ap.parse_args()
    case = se.cases([args.variant])[0]
    keys = {r: secrets.token_urlsafe(24) for r in ("operator", "integrator")}
    with tempfile.TemporaryDirectory() as tmp:
        env = {
            "DCOPILOT_DATABASE_URL": f"sqlite:///{Path(tmp) / 'trace.db'}",
            "DCOPILOT_MODELS_DIR": str(args.models.resolve()),
            "DCOPILOT_API_KEYS": ",".join(f"{r}:trace-{r}:{k}" for r, k in keys.items()),
            "DCOPILOT_ACCESS_LOG": "false",
            "DCOPILOT_STALENESS_CLOCK": "zone",
            "DCOPILOT_TELEMETRY_AUTO_REGENERATE": "false",
        }
        with ServiceProcess(env, Path(tmp) / "service.log") as svc:
            client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
            sim = se._sim(case, args.days, 180, 0, se.SERVICE_GRID)
            fs = sim.spec
            zones = [f"trace-{i}-{secrets.token_hex(2)}" for i in range(sim.n)]
            for zid, mu, psi in zip(zones, sim.mu, sim.psi, strict=True):
                client.put_zone(zid, case.family, mu, psi, auto_mu=False)
            print(
                f"{case.name} (family {case.family}); per zone: zone C/setpoint, p|f, reasons, {fs.action_names}"
            )
            base = se.EPOCH + timedelta(days=180)
            try:
                for k in range(sim.episode_steps):
                    obs = sim.physical_obs()
                    stamp = (base + timedelta(minutes=15 * k)).timestamp()
                    act = np.empty((sim.n, len(fs.action_names)))
                    cols = []
                    for i, zid in enumerate(zones):
                        o = dict(zip(fs.obs_names, map(float, obs[i]), strict=True))
                        resp = client.post_action(zid, stamp, o)
                        act[i] = [resp["setpoints"][n] for n in fs.action_names]
                        sp = sim.psi[i]["temperature_setpoint"]
                        cols.append(_line(o["zone_air_temperature"], sp, resp, act[i]))
                    if k % args.every == 0:
                        print(f"{k:4d} " + " | ".join(cols), flush=True)
                    sim.set_actions(act)
                    sim.step()
            finally:
                client.close()


if __name__ == "__main__":
    main()
