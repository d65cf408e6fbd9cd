"""``python -m offline onboard``: a site from its BMS trend log to a pinned, accepted site artefact.

    python -m offline onboard --trend-log site.csv --points site.points.yaml --family a --site hall3

Steps (each prints a progress line with the elapsed time and an estimate of what is left):

1. identify: ``plant identify`` on the log -> ``<out>/<site>.yaml`` (the calibrated scene) and its report
   ``<out>/<site>.report.md`` (PNG plots, fit quality, extrapolated parameters);
2. build: the site artefact ``<family>@<site>`` on that scene with the family's recorded configuration
   (``models/<family>/resolved_config.yaml``; ``--config``/``--budget``/``--set`` as for ``offline build``);
3. pin: the artefact's manifest sha256 in ``<out>/models/artefact-pins.json`` is checked;
4. acceptance: the site artefact in closed loop on the calibrated scene under the log's own load
   (utilisation) and weather (outdoor dry and wet bulb, hourly), against the HVAC energy the site logged
   over the same rows; then a summary of what to do next.

It lives in ``offline`` (not ``plant``) because it runs a build: offline -> plant is the dependency
direction (RULES.md), and ``plant`` must not import ``offline``. Written to ``<out>`` (default
``runs/onboard_<site>``): the scene, the report, ``models/<family>@<site>``, ``build/`` and
``acceptance.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# measured on 2 shared cores (issue 25): identify ~35 s, the family-a site build at the recorded budget
# ~1,900 s; used only for the progress line's estimate
ESTIMATE_S = {"identify": 40.0, "build": 1900.0, "pin": 1.0, "acceptance": 30.0}


def register(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "onboard", help="identify a site's trend log, build, pin and accept its artefact"
    )
    p.add_argument("--trend-log", type=Path, required=True, help="CSV or Parquet export of the BMS")
    p.add_argument("--points", type=Path, required=True, help="point map YAML (column and unit per point)")
    p.add_argument("--family", required=True, help="base family a..e")
    p.add_argument("--site", required=True, help="site id ([a-z0-9-]); the artefact is <family>@<site>")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/onboard_<site>)")
    p.add_argument("--config", default=None, help="build configuration (default: the recorded one)")
    p.add_argument("--budget", default="default", help="build budget preset (default: the recorded config)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="build override")
    p.add_argument("--setpoint", type=float, default=24.0, help="zone setpoint of the acceptance run, C")
    p.add_argument("--bootstrap", type=int, default=16, help="identification day-bootstrap refits")
    p.set_defaults(func=run)
    return p


class Progress:
    """One line per step: what finished, its time, the elapsed total and the estimate of what is left."""

    def __init__(self, steps: list[str], scale: dict[str, float]) -> None:
        self.t0, self.steps, self.scale = time.perf_counter(), steps, scale

    def start(self, step: str) -> float:
        left = sum(self.scale[s] for s in self.steps[self.steps.index(step) :])
        i = self.steps.index(step) + 1
        print(f"[onboard {i}/{len(self.steps)} {step}] start; elapsed {self.elapsed():.0f} s, "
              f"estimate ~{left / 60:.1f} min left", flush=True)  # fmt: skip
        return time.perf_counter()

    def done(self, step: str, t: float, what: str) -> None:
        i = self.steps.index(step) + 1
        print(f"[onboard {i}/{len(self.steps)} {step}] done in {time.perf_counter() - t:.0f} s "
              f"(elapsed {self.elapsed():.0f} s): {what}", flush=True)  # fmt: skip

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


@dataclass(frozen=True)
class Acceptance:
    steps: int
    mean_violation_c: float
    worst_violation_c: float
    hvac_kwh: float
    logged_hvac_kwh: float

    @property
    def energy_ratio(self) -> float:
        return self.hvac_kwh / self.logged_hvac_kwh if self.logged_hvac_kwh > 0 else math.nan


def _filled(x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x)
    if not ok.any():
        raise ValueError("a series with no values")
    i = np.arange(x.size)
    return np.interp(i, i[ok], x[ok])


def acceptance(art_dir: Path, scene_path: Path, trend_log: Path, points: Path, family: str,
               server_units: float, setpoint: float) -> Acceptance:  # fmt: skip
    """The site artefact in closed loop on the calibrated scene, replaying the log's utilisation and
    weather on the log's own 15-minute grid; HVAC energy against the log's over the rows it metered."""
    from offline.common.config import load_config
    from plant.core import STEP_SECONDS, DCManager
    from plant.identify.trendlog import load_point_map, read_trend_log
    from plant.scene import load_scene
    from plant.spec import get_family
    from policy_artefact import load_artefact

    # the policy interface the artefact was built with (previous actions, plant-context inputs)
    recorded = art_dir / "resolved_config.yaml"
    fs = load_config(family, recorded).env.family(family) if recorded.is_file() else get_family(family)
    art = load_artefact(art_dir)
    names = [o.name for o in art.manifest.observations]
    if list(fs.obs_names) != names:
        raise ValueError(f"{art_dir}: observations {names} are not the family interface {list(fs.obs_names)}")
    log = read_trend_log(trend_log, load_point_map(points))
    grid = np.arange(log.time[0], log.time[-1] + 1.0, STEP_SECONDS)
    idx = np.searchsorted(log.time, grid)
    on_grid = (idx < log.time.size) & (np.abs(log.time[np.minimum(idx, log.time.size - 1)] - grid) < 1.0)

    def series(name: str) -> np.ndarray:
        out = np.full(grid.size, np.nan)
        out[on_grid] = log.values[name][idx[on_grid]]
        return out

    n = grid.size
    days = n * STEP_SECONDS / 86400.0
    start_day = int(((log.time[0] - STEP_SECONDS) % (365 * 86400.0)) // 86400.0)
    sim = DCManager(fs, [{"server_units": server_units}], [{"temperature_setpoint": setpoint}], days=days,
                    scene=load_scene(scene_path), start_day=start_day)  # fmt: skip
    sim.reset_one(0, np.random.default_rng(0))
    util = series("workload_utilisation") if log.has("workload_utilisation") else None
    if util is not None:
        sim.schedule[0, :n] = _filled(util)
        sim.schedule[0, n:] = sim.schedule[0, n - 1]
    wx = sim.wx.copy()  # hourly rows (dry bulb, humidity ratio, pressure, wet bulb), indexed by hour of year
    hours = ((sim.minute[0] + np.arange(n) * STEP_SECONDS / 60.0) // 60).astype(int) % wx.shape[0]
    db = _filled(series("outdoor_dry_bulb"))
    wb = _filled(series("outdoor_wet_bulb")) if log.has("outdoor_wet_bulb") else None
    for h in np.unique(hours):
        wx[h, 0] = float(db[hours == h].mean())
        if wb is not None:
            wx[h, 3] = float(wb[hours == h].mean())
    sim.wx = wx
    policy = art.generate({"server_units": server_units}, {"temperature_setpoint": setpoint})
    logged = series("hvac_power") if log.has("hvac_power") else np.full(n, np.nan)
    viol, energy, logged_kwh = [], 0.0, 0.0
    for k in range(n):
        act = policy.action(sim.physical_obs()[0])
        sim.set_actions(np.asarray(act, dtype=np.float64)[None, :])
        m = sim.step()
        viol.append(float(m["temperature_violation"][0]))
        if np.isfinite(logged[k]):
            energy += float(m["hvac_energy"][0])
            logged_kwh += float(logged[k]) * STEP_SECONDS / 3600.0
    v = np.array(viol)
    return Acceptance(n, float(v.mean()), float(v.max()), energy, logged_kwh)


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    from plant.identify.cli import run_identify
    from plant.identify.report_file import read_provenance, report_path
    from plant.scene import load_scene
    from policy_artefact import site_family_id
    from policy_artefact.pins import PINS_FILE, read_pins

    out = args.out or Path("runs") / f"onboard_{args.site}"
    out.mkdir(parents=True, exist_ok=True)
    scene = out / f"{args.site}.yaml"
    fid = site_family_id(args.family, args.site)
    models = out / "models"
    art_dir = models / fid
    scale = dict(ESTIMATE_S)
    if args.budget != "default" or args.set:
        scale["build"] = 600.0  # a reduced budget: a rough guess only
    prog = Progress(["identify", "build", "pin", "acceptance"], scale)

    t = prog.start("identify")
    rc = run_identify(args.trend_log, args.points, args.family, scene, bootstrap=args.bootstrap)
    if rc:
        return rc
    prov = read_provenance(scene)
    assert prov is not None  # written by run_identify
    prog.done("identify", t, f"{scene}, report {report_path(scene)}")

    t = prog.start("build")
    build = ["build", "--family", args.family, "--scene", str(scene), "--site", args.site,
             "--out", str(art_dir), "--work-dir", str(out / "build"), "--budget", args.budget]  # fmt: skip
    if args.config:
        build += ["--config", args.config]
    for s in args.set:
        build += ["--set", s]
    # the build in its own process, as `python -m offline build` (the CLI imports this module: no import circle)
    rc = subprocess.run([sys.executable, "-m", "offline", *build], check=False).returncode
    if rc:
        return rc
    prog.done("build", t, str(art_dir))

    t = prog.start("pin")
    pins = read_pins(models / PINS_FILE)
    if fid not in pins:
        print(f"onboard: {fid} is not pinned in {models / PINS_FILE}")
        return 2
    prog.done("pin", t, f"{fid} pinned in {models / PINS_FILE} ({pins[fid][:12]}...)")

    t = prog.start("acceptance")
    # the calibrated scene's own server count: the identified IT line's base over the peak per server (what
    # the online server-unit estimate finds), not mu's design load extrapolated to 25 C
    units = float(load_scene(scene).server_units)
    acc = acceptance(art_dir, scene, args.trend_log, args.points, args.family, units, args.setpoint)
    text = _summary(args, fid, scene, art_dir, models, acc, units, prov.extrapolated)
    (out / "acceptance.md").write_text(text)
    prog.done("acceptance", t, str(out / "acceptance.md"))
    print(text)
    print(f"onboard: finished in {prog.elapsed():.0f} s")
    return 0


def _summary(args: argparse.Namespace, fid: str, scene: Path, art_dir: Path, models: Path, acc: Acceptance,
             units: float, extrapolated: list[Any]) -> str:  # fmt: skip
    lines = [
        f"# Onboarding {fid}",
        "",
        f"Acceptance: the site artefact in closed loop on `{scene.name}` replaying the log's load and weather "
        f"({acc.steps} steps of 15 min, setpoint {args.setpoint:g} C, {units:.1f} server units):",
        "",
        f"- mean violation {acc.mean_violation_c:.3f} C, worst step {acc.worst_violation_c:.3f} C",
        f"- HVAC energy {acc.hvac_kwh:.0f} kWh against the {acc.logged_hvac_kwh:.0f} kWh the site logged over "
        f"the same rows (ratio {acc.energy_ratio:.3f})",
        "",
        "## What to do next",
        "",
        f"1. Read the identification report `{scene.stem}.report.md` (fit quality, extrapolated parameters).",
    ]
    if extrapolated:
        names = sorted({e.parameter for e in extrapolated})
        lines.append(
            f"   Extrapolated: {', '.join(names)}; log days that reach those ranges to pin them down."
        )
    lines += [
        f"2. Copy `{art_dir}` into the service's models folder and merge its pin from "
        f"`{models / 'artefact-pins.json'}` (or run `python -m service pin-artefacts`).",
        f"3. Create the zone with family `{fid}` and wire telemetry as docs/integration.md says.",
        "4. Watch the zone's server-unit estimate on the console for the first day: it should stay near "
        f"{units:.1f}.",
    ]
    return "\n".join(lines) + "\n" + json.dumps({"acceptance": acc.__dict__}) + "\n"
