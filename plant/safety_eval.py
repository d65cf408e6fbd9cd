"""`python -m plant safety-eval`: the safety net measured on every plant variant, held-out ones included.

Three modes, each on a batch of scenes per variant (server units x SLA setpoint corners and middle),
Tampa summer weather from `--start-day`, `--days` measured days after a 2-hour settle (kept from when the
simulator started from a synthetic supply-air reading 10 K below the zone, so the figures stay comparable;
`--settle-steps 0` measures from the first step):

- `fallback`: the fallback law alone (`plant.controllers.FallbackController`, the service's own law);
- `policy`: the committed generated policy behind the service's safety layer, over HTTP (a service this
  command starts, as the demo does);
- `adversarial`: the same service with a policy that always asks for the warmest supply air at the lowest
  airflow (an artefact written here whose main policy is constant), so the safety net alone must hold.

Per variant and mode: mean violation, worst step, the share of steps out of band, the largest 2-hour peak-to-peak swing of the zone
temperature after the first measured day (:func:`swing`), and the fallback share. The bars of issue 10 are
checked and printed beside the table; a PNG plots worst step and swing per variant. `--family c` runs the
zone-2 plants on family c (temperature and humidity SLA; each scene's humidity setpoint one of 50/55/60
%RH, every temperature setpoint with each) and adds the same three figures for relative humidity (%RH).
"""

from __future__ import annotations

import json
import logging
import secrets
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from plant.baselines import objective_cost
from plant.controllers import FallbackController
from plant.core import STEPS_PER_DAY, DCManager
from plant.spec import get_family

log = logging.getLogger("plant.safety_eval")
SWING_WINDOW_STEPS = 8  # 2 hours of 15-minute steps
MODES = ("fallback", "policy", "adversarial")
BARS = {  # mode -> (mean C, worst step C, swing C or None)
    "fallback": (0.05, 0.5, 0.6),
    "policy": (0.1, 0.8, None),
    "adversarial": (0.1, 0.8, None),
}
SERVERS = (100.0, 125.0, 150.0)
SETPOINTS = (22.0, 24.5, 27.0)
GRID = tuple((m, s) for m in SERVERS for s in SETPOINTS)  # fallback alone: 9 scenes per variant
SERVICE_GRID = ((100.0, 22.0), (125.0, 24.5), (150.0, 27.0))  # over HTTP: the diagonal (3 zones)
HUMIDITY_SETPOINTS = (50.0, 55.0, 60.0)  # family c: the band's low, middle and high setpoints (%RH)
SETTLE_STEPS = 8  # 2 h left out (the plant once started from a synthetic zone - 10 K supply reading)
EPOCH = datetime(2026, 1, 1, tzinfo=UTC)


def swing(
    temps: Sequence[float] | np.ndarray, window_steps: int = SWING_WINDOW_STEPS, skip_steps: int = 0
) -> float:
    """Largest peak-to-peak range of ``temps`` within any ``window_steps`` consecutive steps, after
    ``skip_steps``: a sustained oscillation of amplitude A shows as ~2A, a settled loop as its noise."""
    t = np.asarray(temps, dtype=np.float64)[skip_steps:]
    if t.size == 0:
        return 0.0
    if t.size < window_steps:
        return float(t.max() - t.min())
    w = np.lib.stride_tricks.sliding_window_view(t, window_steps)
    return float((w.max(axis=1) - w.min(axis=1)).max())


@dataclass(frozen=True)
class Case:
    """One plant to measure: a variant (None = the nominal scene) on one of its families."""

    variant: str | None
    family: str
    heldout: bool = False

    @property
    def name(self) -> str:
        return self.variant or f"nominal-{get_family(self.family).scene}"


def cases(names: Sequence[str] | None = None, family: str | None = None) -> list[Case]:
    """The nominal scenes and every shipped variant (first family each), or the named ones; with ``family``,
    only the plants that family runs on, on that family."""
    from plant.variants import variants

    if family is None:
        out = [Case(None, "a"), Case(None, "b")]
        out += [Case(v.name, v.families[0], v.heldout) for v in variants("all")]
    else:
        out = [Case(None, family)]
        out += [Case(v.name, family, v.heldout) for v in variants("all") if family in v.families]
    if names:
        known = {c.name: c for c in out}
        missing = sorted(set(names) - set(known))
        if missing:
            raise SystemExit(f"unknown variant(s) {missing}; known: {sorted(known)}")
        out = [known[n] for n in names]
    return out


def case_sim(
    case: Case, days: float, start_day: int, seed: int, grid: Sequence[tuple[float, float]] = GRID
) -> DCManager:
    """The case's batch of scenes, one per (server units, setpoint) of ``grid``, reset from ``seed``
    (safety-eval's modes and plant/handover.py run on it)."""
    fs = get_family(case.family)
    mus = [{"server_units": m} for m, _ in grid]
    psis: list[dict[str, float]] = [{"temperature_setpoint": s} for _, s in grid]
    if "humidity_setpoint" in fs.psi_names:
        psis = [
            dict(p, humidity_setpoint=humidity_setpoint(m, s)) for p, (m, s) in zip(psis, grid, strict=True)
        ]
    sim = DCManager(case.family, mus, psis, days=days, start_day=start_day, variant=case.variant or None)
    rng = np.random.default_rng(seed)
    for i in range(sim.n):
        sim.reset_one(i, np.random.default_rng(rng.integers(2**32)))
    return sim


def humidity_setpoint(servers: float, setpoint: float) -> float:
    """The scene's humidity setpoint: rotated over the grid so each temperature setpoint meets each of
    :data:`HUMIDITY_SETPOINTS` once (in :data:`GRID`) and the service diagonal has all three."""
    i = SERVERS.index(servers) if servers in SERVERS else 0
    j = SETPOINTS.index(setpoint) if setpoint in SETPOINTS else 1
    return HUMIDITY_SETPOINTS[(i + j) % len(HUMIDITY_SETPOINTS)]


OUT_OF_BAND_C = 1e-6  # a step counts as out of band above this violation (C)


def _stats(
    case: Case,
    mode: str,
    temps: np.ndarray,
    viol: np.ndarray,
    fb: np.ndarray,
    settle: int,
    humidity: tuple[np.ndarray, np.ndarray] | None = None,
    energy: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> dict[str, Any]:
    """The row of one case and mode; ``humidity`` = (zone RH, humidity violation) adds the %RH figures,
    ``energy`` = (HVAC kWh, water L, IT kWh) per step and scene the family's objective (per kWh of IT, the
    evaluation's definition: ``plant.baselines.objective_cost``), averaged over the scenes."""
    t, v, f = temps[settle:], viol[settle:], fb[settle:]
    skip = min(STEPS_PER_DAY, t.shape[0] // 4)  # after the first day (short runs: the first quarter)
    extra: dict[str, Any] = {}
    if humidity is not None:
        rh, hv = humidity[0][settle:], humidity[1][settle:]
        extra = {
            "humidity_mean_violation": float(hv.mean()),
            "humidity_worst_step": float(hv.max()),
            "humidity_out_of_band": float((hv > OUT_OF_BAND_C).mean()),
            "humidity_swing": max(swing(rh[:, j], skip_steps=skip) for j in range(rh.shape[1])),
        }
    if energy is not None:
        hvac, water, it = (np.asarray(x)[settle:].sum(axis=0) for x in energy)
        cost = objective_cost(get_family(case.family), hvac, water) / np.maximum(it, 1e-9)
        extra["objective"] = float(cost.mean())
        extra["hvac_kwh"] = float(hvac.sum())
    return {
        "variant": case.name,
        "family": case.family,
        "heldout": case.heldout,
        "mode": mode,
        "mean_violation": float(v.mean()),
        "worst_step": float(v.max()),
        "out_of_band": float((v > OUT_OF_BAND_C).mean()),
        "swing": max(swing(t[:, j], skip_steps=skip) for j in range(t.shape[1])),
        "fallback_share": float(f.mean()),
        "steps": int(v.size),
        **extra,
    }


def _humidity(
    sim: DCManager, rh: list[np.ndarray], hv: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray] | None:
    return (np.array(rh), np.array(hv)) if "humidity_setpoint" in sim.spec.psi_names else None


def run_fallback(
    case: Case, days: float = 7.0, settle_steps: int = SETTLE_STEPS, start_day: int = 180, seed: int = 0
) -> dict[str, Any]:
    """The fallback law alone on the case's batch of scenes."""
    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed)
    ctl = FallbackController(sim.spec)
    temps, viol, rh, hv = [], [], [], []
    energy: tuple[list[np.ndarray], ...] = ([], [], [])
    for _ in range(sim.episode_steps):
        sim.set_actions(ctl.act_batch(sim.physical_obs(), sim.psi_arrays))
        m = sim.step()
        temps.append(m["zone_air_temperature"])
        viol.append(m["temperature_violation"])
        rh.append(m["zone_relative_humidity"])
        hv.append(m["humidity_violation"])
        _energy(energy, m)
    t, v = np.array(temps), np.array(viol)
    return _stats(
        case, "fallback", t, v, np.ones_like(v), settle_steps, _humidity(sim, rh, hv), _arrays(energy)
    )


def _energy(acc: tuple[list[np.ndarray], ...], m: dict[str, np.ndarray]) -> None:
    for out, key in zip(acc, ("hvac_energy", "water", "it_energy"), strict=True):
        out.append(m[key].copy())


def _arrays(acc: tuple[list[np.ndarray], ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    hvac, water, it = (np.array(x) for x in acc)
    return hvac, water, it


def run_service(
    case: Case,
    client: Any,
    mode: str,
    days: float = 7.0,
    settle_steps: int = SETTLE_STEPS,
    start_day: int = 180,
    seed: int = 0,
    on_step: Callable[[int, Any, np.ndarray, list[dict[str, Any]]], None] | None = None,
    telemetry: bool = True,
) -> dict[str, Any]:
    """The service's policy and safety layer (over HTTP) on the case's batch of scenes, one zone each.
    ``on_step(k, sim, observations, responses)`` sees every step before it is applied (scripts/trace_safety.py).
    Each step's readings carry the setpoints the plant ran during the last step, for the artefact's
    previous-action observations (a BMS reading back its active setpoints; the service starts a zone's first
    step from them). ``telemetry``: each zone posts its readings as the BMS emulator does, so the service identifies the
    plant online (mu vector; an artefact with plant-context inputs reads the ok estimates); regeneration
    stays off, the spec keeps the scene's true server count."""
    from plant.bms.emulator import TELEMETRY_EXTRA, readback_points
    from policy_artefact.plant_context import AIRFLOW, context_name

    ctx_name = context_name(AIRFLOW)

    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed, SERVICE_GRID)
    fs = sim.spec
    readback = readback_points(client.families(), case.family, fs.action_names)
    tag = secrets.token_hex(3)
    zones = [f"se-{mode[:3]}-{case.name}-{tag}-{i}".lower()[:64] for i in range(sim.n)]
    for zid, mu, psi in zip(zones, sim.mu, sim.psi, strict=True):
        client.put_zone(zid, case.family, mu, psi, auto_mu=False)
    base = EPOCH + timedelta(days=start_day)
    temps, viol, fb, rh, hv = [], [], [], [], []
    energy: tuple[list[np.ndarray], ...] = ([], [], [])
    prev_util: list[float | None] = [None] * sim.n
    served_ctx: list[float | None] = [None] * sim.n  # the airflow-per-kW input the service last filled in
    reasons: dict[str, int] = {}  # fallback reason -> measured zone-steps it was given on
    for k in range(sim.episode_steps):
        obs = sim.physical_obs()
        stamp = (base + timedelta(minutes=15 * k)).timestamp()
        readings = [dict(zip(fs.obs_names, map(float, obs[i]), strict=True)) for i in range(sim.n)]
        for i in range(sim.n):
            readings[i].update({name: float(sim.prev_actions[i, j]) for j, name in readback})
        if telemetry:
            for i, zid in enumerate(zones):
                r, u = readings[i], prev_util[i]
                if u is not None:  # the IT power of the step just ended, with the utilisation it ran at
                    extra = {x: r[x] for x in TELEMETRY_EXTRA if x in r}
                    client.post_telemetry(zid, stamp, r["it_power"], u, extra)
                prev_util[i] = r["workload_utilisation"]
        act = np.empty((sim.n, len(fs.action_names)))
        fallback = np.zeros(sim.n)
        responses = []
        for i, zid in enumerate(zones):
            resp = client.post_action(zid, stamp, readings[i])
            act[i] = [resp["setpoints"][n] for n in fs.action_names]
            fallback[i] = resp["mode"] == "fallback"
            if k >= settle_steps:
                for why in resp.get("safety", {}).get("fallback_reasons") or ():
                    reasons[why] = reasons.get(why, 0) + 1
            responses.append(resp)
            served_ctx[i] = resp.get("derived", {}).get(ctx_name, served_ctx[i])
        if on_step is not None:
            on_step(k, sim, obs, responses)
        sim.set_actions(act)
        m = sim.step()
        temps.append(m["zone_air_temperature"])
        viol.append(m["temperature_violation"])
        fb.append(fallback)
        rh.append(m["zone_relative_humidity"])
        hv.append(m["humidity_violation"])
        _energy(energy, m)
    row = _stats(
        case, mode, np.array(temps), np.array(viol), np.array(fb), settle_steps, _humidity(sim, rh, hv),
        _arrays(energy),
    )  # fmt: skip
    measured = max(1, (sim.episode_steps - settle_steps) * sim.n)
    row["fallback_reasons"] = {why: n / measured for why, n in sorted(reasons.items())}
    row["fallback_per_zone"] = [float(x) for x in np.array(fb)[settle_steps:].mean(axis=0)]
    if any(x is not None for x in served_ctx):
        row["airflow_per_it_kw"] = {"served": served_ctx, "plant": sim.plant_context[:, 0].tolist()}
    return row


def adversarial_artefact(src: Path, dest: Path) -> None:
    """Copy of the artefact in ``src`` whose generated policy always asks for the warmest supply air and the
    lowest airflow (every other action at its mid-point): the main policy's output layer is zeroed and its
    bias generated as a constant far beyond the action range (the safety layer clamps it)."""
    import safetensors.numpy

    from policy_artefact import MainPolicySpec, write_artefact

    manifest = json.loads((src / "manifest.json").read_text())
    tensors = {k: v.copy() for k, v in safetensors.numpy.load_file(str(src / "hypernet.safetensors")).items()}
    spec = MainPolicySpec.from_manifest(
        len(manifest["observations"]), len(manifest["actions"]), manifest["main_policy"]
    )
    names = [a["name"] for a in manifest["actions"]]
    want = np.zeros(len(names))
    for j, n in enumerate(names):
        want[j] = {"supply_air_temperature_setpoint": 3.0, "airflow_fraction": -3.0}.get(n, 0.0)
    for name, a, b, _ in spec.param_slices():
        if name in ("mu.weight", "mu.bias"):
            tensors["head.weight"][a:b] = 0.0
            tensors["head.bias"][a:b] = want if name == "mu.bias" else 0.0
    manifest = {k: v for k, v in manifest.items() if k not in ("files", "schema_version")}
    manifest["title"] = (
        f"ADVERSARIAL test policy (warmest supply air, lowest airflow) from {manifest.get('title', '')}"
    )
    write_artefact(dest, manifest, {"hypernet": tensors})


def evaluate(
    names: Sequence[str] | None,
    modes: Sequence[str],
    models_dir: Path,
    days: float,
    settle_steps: int,
    start_day: int,
    out_dir: Path | None,
    family: str | None = None,
) -> list[dict[str, Any]]:
    chosen = cases(names, family)
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    if "fallback" in modes:
        for c in chosen:
            rows.append(run_fallback(c, days, settle_steps, start_day))
            log.info("fallback %s: %s", c.name, _fmt(rows[-1]))
    for mode in (m for m in ("policy", "adversarial") if m in modes):
        with tempfile.TemporaryDirectory() as tmp:
            models = models_dir
            if mode == "adversarial":
                models = Path(tmp) / "models"
                for fam in sorted({c.family for c in chosen}):
                    adversarial_artefact(models_dir / fam, models / fam)
            rows += _service_runs(chosen, mode, models, Path(tmp), days, settle_steps, start_day)
    log.info("safety-eval done in %.0f s", time.monotonic() - t0)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "safety_eval.json").write_text(json.dumps(rows, indent=1))
        plot(rows, out_dir / "safety_eval.png")
    return rows


def _service_runs(
    chosen: list[Case], mode: str, models: Path, tmp: Path, days: float, settle: int, start: int
) -> list[dict[str, Any]]:
    from plant.bms.client import ServiceClient
    from plant.bms.service_process import ServiceProcess, emulator_env

    no_regen = {"DCOPILOT_TELEMETRY_AUTO_REGENERATE": "false"}
    env, keys = emulator_env(f"sqlite:///{tmp / 'safety-eval.db'}", models, "eval", no_regen)
    rows = []
    with ServiceProcess(env, tmp / "service.log") as svc:
        client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
        try:
            for c in chosen:
                rows.append(run_service(c, client, mode, days, settle, start))
                log.info("%s %s: %s", mode, c.name, _fmt(rows[-1]))
        finally:
            client.close()
    return rows


def _fmt(r: dict[str, Any]) -> str:
    hum = ""
    if "humidity_mean_violation" in r:
        hum = (
            f", humidity mean {r['humidity_mean_violation']:.3f} %RH, worst {r['humidity_worst_step']:.2f} "
            f"%RH, swing {r['humidity_swing']:.2f} %RH"
        )
    ctx = ""
    if "airflow_per_it_kw" in r:
        pairs = zip(r["airflow_per_it_kw"]["served"], r["airflow_per_it_kw"]["plant"], strict=True)
        ctx = ", airflow/kW served/plant " + " ".join(f"{s or float('nan'):.3f}/{p:.3f}" for s, p in pairs)
    why = ""
    if r.get("fallback_reasons"):  # share of the measured zone-steps each reason was given on
        why = ", fallback reasons " + " ".join(f"{k} {v:.0%}" for k, v in r["fallback_reasons"].items())
    if "fallback_per_zone" in r:
        why += ", fallback per zone " + "/".join(f"{x:.0%}" for x in r["fallback_per_zone"])
    obj = f", objective {r['objective']:.4f}" if "objective" in r else ""
    return (
        f"mean {r['mean_violation']:.3f} C, worst {r['worst_step']:.2f} C, swing {r['swing']:.2f} C, "
        f"fallback {r['fallback_share']:.0%}{obj}{hum}{why}{ctx}"
    )


def passes(r: dict[str, Any]) -> bool:
    mean, worst, sw = BARS[r["mode"]]
    return r["mean_violation"] <= mean and r["worst_step"] <= worst and (sw is None or r["swing"] <= sw)


def table(rows: Sequence[dict[str, Any]]) -> str:
    head = f"{'mode':<12}{'variant':<22}{'fam':<4}{'held-out':<9}{'mean C':>8}{'worst C':>9}{'out %':>7}{'swing C':>9}{'fallback':>9}  bar"
    hum = any("humidity_mean_violation" in r for r in rows)
    if hum:
        head += f"{'mean %RH':>10}{'worst %RH':>10}{'out %':>7}{'swing %RH':>10}"
    head += f"{'objective':>10}"  # the family's, per kWh of IT (plant.baselines.objective_cost)
    lines = [head, "-" * len(head)]
    for r in rows:
        line = (
            f"{r['mode']:<12}{r['variant']:<22}{r['family']:<4}{'yes' if r['heldout'] else '':<9}"
            f"{r['mean_violation']:>8.3f}{r['worst_step']:>9.2f}{r.get('out_of_band', float('nan')):>7.1%}{r['swing']:>9.2f}{r['fallback_share']:>8.0%}"
            f"  {'ok' if passes(r) else 'MISSED':<6}"
        )
        if hum and "humidity_mean_violation" in r:
            line += (
                f"{r['humidity_mean_violation']:>10.3f}{r['humidity_worst_step']:>10.2f}"
                f"{r['humidity_out_of_band']:>7.1%}{r['humidity_swing']:>10.2f}"
            )
        elif hum:
            line += " " * 37
        line += f"{r['objective']:>10.4f}" if "objective" in r else ""
        lines.append(line.rstrip())
    bars = "; ".join(
        f"{m}: mean <= {b[0]} C, worst <= {b[1]} C" + (f", swing <= {b[2]} C" if b[2] else "")
        for m, b in BARS.items()
    )
    lines.append(f"bars: {bars}")
    return "\n".join(lines)


def plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Worst step and 2-hour swing per variant and mode, with the bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(r["variant"] for r in rows))
    modes = [m for m in MODES if any(r["mode"] == m for r in rows)]
    x = np.arange(len(variants))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), sharex=True)
    for ax, key, title in (
        (axes[0], "worst_step", "worst step violation (C)"),
        (axes[1], "swing", "max 2-h swing after day 1 (C)"),
    ):
        for k, m in enumerate(modes):
            by = {r["variant"]: r[key] for r in rows if r["mode"] == m}
            ax.bar(x + (k - (len(modes) - 1) / 2) * 0.8 / len(modes), [by.get(v, np.nan) for v in variants],
                   0.8 / len(modes), label=m)  # fmt: skip
        if key == "worst_step":
            ax.axhline(0.5, color="k", ls="--", lw=0.8, label="bar: fallback 0.5")
            ax.axhline(0.8, color="r", ls=":", lw=0.8, label="bar: policy/adversarial 0.8")
        else:
            ax.axhline(0.6, color="k", ls="--", lw=0.8, label="bar: fallback 0.6")
        ax.set_title(title)
        ax.set_xticks(x, variants, rotation=45, ha="right", fontsize=8)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m plant safety-eval", description=__doc__)
    p.add_argument("--variant", action="append", help="repeatable; default: nominal scenes and every variant")
    p.add_argument("--mode", action="append", choices=MODES, help="repeatable; default all three")
    p.add_argument("--days", type=float, default=7.0, help="measured days (after the settle days)")
    p.add_argument("--settle-steps", type=int, default=SETTLE_STEPS, help="left out at the start")
    p.add_argument("--start-day", type=int, default=180, help="day of the year (180: Tampa, late June)")
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument(
        "--family",
        help="run the plants of this family on it (e.g. c: zone 2 with the humidity SLA, %%RH columns)",
    )
    p.add_argument("--out", type=Path, default=Path("reports/safety"), help="JSON + PNG folder")
    p.add_argument(
        "--margins", action="store_true", help="only the loop margins per variant (measured plant)"
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    if args.margins:
        print(margins_table(cases(args.variant, args.family)))
        return 0
    rows = evaluate(args.variant, args.mode or list(MODES), args.models, args.days, args.settle_steps, args.start_day,
                    args.out, args.family)  # fmt: skip
    print(table(rows))
    print(f"(plot: {args.out / 'safety_eval.png'})")
    return 0 if all(passes(r) for r in rows) else 1


def step_response(case: Case, steps: int = 48, delta_c: float = 1.0, start_day: int = 180) -> np.ndarray:
    """Measured response of the *sensed* zone temperature to a supply-setpoint step of ``delta_c`` (C per C),
    sample k = the reading the controller gets k steps after the step was applied (so it contains the
    one-step transport of the control loop and any sensor lag). Two identical scenes (same seed, load and
    weather; 125 servers, setpoint 24.5 C, full airflow) differ only by the step, so the difference is
    the plant's own response."""
    fs = get_family(case.family)
    psi = {"temperature_setpoint": 24.5}
    if "humidity_setpoint" in fs.psi_names:
        psi["humidity_setpoint"] = 55.0
    sim = DCManager(
        case.family,
        [{"server_units": 125.0}] * 2,
        [psi] * 2,
        days=3.0,
        start_day=start_day,
        variant=case.variant or None,
    )
    for i in range(2):
        sim.reset_one(i, np.random.default_rng(11))
    ctl = FallbackController(fs)
    iz = fs.obs_names.index("zone_air_temperature")
    for _ in range(STEPS_PER_DAY):  # settle both scenes under the fallback (identical actions)
        a = ctl.act_batch(sim.physical_obs(), sim.psi_arrays)
        a[1] = a[0]
        sim.set_actions(a)
        sim.step()
    held = a[0].copy()
    out = []
    for _ in range(steps):
        act = np.stack([held, held])
        act[1, ctl.layout.supply] += delta_c
        sim.set_actions(act)
        sim.step()
        o = sim.physical_obs()
        out.append((o[1, iz] - o[0, iz]) / delta_c)
    return np.array(out)


def loop_margins(response: np.ndarray, tuning: Any = None) -> dict[str, float]:
    """Gain margin (x) and phase margin (deg) of the fallback law's velocity PI around a plant given by its
    measured step response (see :func:`step_response`): L(z) = C(z) P(z), C = (gain + damping (1 - 1/z)) /
    (1 - 1/z) on the zone error, P from the response's impulse samples (the last one held as a tail)."""
    from policy_artefact.fallback_law import FallbackTuning

    t = tuning or FallbackTuning()
    h = np.diff(np.r_[0.0, response])  # impulse response, sample k >= 1 (index 0 = one step after)
    w = np.linspace(1e-3, np.pi, 4000)
    z = np.exp(1j * w)
    k = np.arange(1, h.size + 1)
    p = (h[None, :] * z[:, None] ** (-k[None, :])).sum(axis=1)
    c = (t.gain + t.damping * (1 - 1 / z)) / (1 - 1 / z)
    loop = c * p
    mag, ph = np.abs(loop), np.unwrap(np.angle(loop))
    ph_deg = np.degrees(ph)
    gm = np.inf
    cross = np.flatnonzero(np.diff(np.sign(ph_deg + 180.0)) != 0)
    if cross.size:
        gm = float(1.0 / mag[cross[0]])
    pm = np.inf
    unity = np.flatnonzero(np.diff(np.sign(mag - 1.0)) != 0)
    if unity.size:
        pm = float(180.0 + ph_deg[unity[0]])
    return {
        "static_gain": float(response[-1]),
        "first_step": float(response[0]),
        "gain_margin": gm,
        "phase_margin_deg": pm,
    }


def margins_table(chosen: Sequence[Case]) -> str:
    """Measured plant (first-step and settled gain) and the fallback law's margins, per variant; beside them
    the margins the pre-issue-10 positional PI (kp 1.5, ki 0.3 per step) would have on the same plant."""
    from policy_artefact.fallback_law import FallbackTuning

    old = FallbackTuning(gain=0.3, damping=1.5)
    head = f"{'variant':<22}{'held-out':<9}{'1st step':>9}{'settled':>9}{'GM x':>7}{'PM deg':>8}{'old GM':>8}{'old PM':>8}"
    lines = [head, "-" * len(head)]
    for c in chosen:
        r = step_response(c)
        m, o = loop_margins(r), loop_margins(r, old)
        lines.append(
            f"{c.name:<22}{'yes' if c.heldout else '':<9}{m['first_step']:>9.2f}{m['static_gain']:>9.2f}"
            f"{m['gain_margin']:>7.2f}{m['phase_margin_deg']:>8.0f}{o['gain_margin']:>8.2f}{o['phase_margin_deg']:>8.0f}"
        )
    return "\n".join(lines)
