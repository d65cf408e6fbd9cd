"""Running safety-eval's modes: the fallback law alone on a batch of scenes (:func:`run_fallback`), the
service's policy and safety layer over HTTP (:func:`run_service`, with the adversarial policy of
:func:`adversarial_artefact`), and every case and mode in one go (:func:`evaluate`)."""

from __future__ import annotations

import json
import logging
import secrets
import tempfile
import time
from collections.abc import Callable, Sequence
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np

from plant.controllers import GAINS, FallbackController, PIController, pi_law
from plant.core import STEPS_PER_DAY, DCManager
from plant.safety_eval.cases import EPOCH, SERVICE_GRID, SETTLE_STEPS, Case, case_sim, cases
from plant.safety_eval.figure import plot
from plant.safety_eval.rows import PIFigures, Row, stats
from plant.safety_eval.tables import summary
from policy_artefact.fallback_law import FallbackTuning

log = logging.getLogger("plant.safety_eval")


def _humidity(
    sim: DCManager, rh: list[np.ndarray], hv: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray] | None:
    return (np.array(rh), np.array(hv)) if "humidity_setpoint" in sim.spec.psi_names else None


def run_fallback(
    case: Case,
    days: float = 7.0,
    settle_steps: int = SETTLE_STEPS,
    start_day: int = 180,
    seed: int = 0,
    results: Path = Path("results"),
    tuning: FallbackTuning | None = None,
) -> Row:
    """The fallback law alone (``tuning``: the law's constants, default its own) on the case's batch of
    scenes, with the tuned PI on the same scenes beside it (:attr:`Row.pi`: its violation and HVAC energy,
    the fallback's energy baseline)."""
    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed)
    ctl = FallbackController(sim.spec, tuning)
    if sim.supervisory:  # as the service wires it: the site loop holds the law's own target
        sim.set_loop_setpoint(sim.psi_arrays["temperature_setpoint"] - ctl.tuning.target_offset_c)
    row = _run_local(case, sim, "fallback", lambda obs: ctl.act_batch(obs, sim.psi_arrays), settle_steps)
    pi = run_pi(case, pi_gains(case.family, results), days, settle_steps, start_day, seed)
    row.pi = PIFigures(pi.mean_violation, pi.worst_step, pi.hvac_kwh or 0.0)
    return row


def pi_gains(family: str, results: Path = Path("results")) -> dict[str, float]:
    """The evaluation's tuned PI gains for ``family`` (``results/raw/<f>/pid.json``, written by
    ``offline.evaluation``), else :class:`plant.controllers.PIController`'s defaults."""
    path = results / "raw" / family / "pid.json"
    if path.exists():
        return {k: float(v) for k, v in json.loads(path.read_text())["info"]["gains"].items() if k in GAINS}
    d = PIController.for_family(family)
    return {k: float(getattr(d, k)) for k in GAINS}


def run_pi(
    case: Case,
    gains: dict[str, float],
    days: float = 7.0,
    settle_steps: int = SETTLE_STEPS,
    start_day: int = 180,
    seed: int = 0,
) -> Row:
    """The tuned PI (:func:`plant.controllers.pi_law`) on the same scenes, weather and seeds: the
    fallback's energy baseline (the "vs PI" column)."""
    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed)
    fs, names = sim.spec, sim.spec.obs_names
    i_t = names.index("zone_air_temperature")
    i_rh = names.index("zone_relative_humidity") if "zone_relative_humidity" in names else None
    rh_sp = sim.psi_arrays.get("humidity_setpoint", np.full(sim.n, 55.0))
    integral = np.zeros(sim.n)

    def act(obs: np.ndarray) -> np.ndarray:
        nonlocal integral
        out, integral = pi_law(
            fs, obs[:, i_t], sim.psi_arrays["temperature_setpoint"], integral, gains,
            None if i_rh is None else obs[:, i_rh], rh_sp,
        )  # fmt: skip
        return np.stack([out[k] for k in fs.action_names], axis=1)

    return _run_local(case, sim, "pi", act, settle_steps)


def _run_local(
    case: Case, sim: DCManager, mode: str, act: Callable[[np.ndarray], np.ndarray], settle_steps: int
) -> Row:
    """``sim`` run to its end under a plant-side controller ``act(physical obs) -> actions``; its row
    (fallback share 1 for the fallback law, 0 for the PI)."""
    temps, viol, rh, hv = [], [], [], []
    energy: tuple[list[np.ndarray], ...] = ([], [], [])
    for _ in range(sim.episode_steps):
        sim.set_actions(act(sim.physical_obs()))
        m = sim.step()
        temps.append(m["zone_air_temperature"])
        viol.append(m["temperature_violation"])
        rh.append(m["zone_relative_humidity"])
        hv.append(m["humidity_violation"])
        _energy(energy, m)
    t, v = np.array(temps), np.array(viol)
    share = np.ones_like(v) if mode == "fallback" else np.zeros_like(v)
    return stats(case, mode, t, v, share, settle_steps, _humidity(sim, rh, hv), _arrays(energy))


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
) -> Row:
    """The service's policy and safety layer (over HTTP) on the case's batch of scenes, one zone each.
    ``on_step(k, sim, observations, responses)`` sees every step before it is applied (scripts/trace_safety.py).
    Each step's readings carry the setpoints the plant ran during the last step, for the artefact's
    previous-action observations (a BMS reading back its active setpoints; the service starts a zone's first
    step from them). ``telemetry``: each zone posts its readings as the BMS emulator does, so the service identifies the
    plant online (mu vector; an artefact with plant-context inputs reads the ok estimates); regeneration
    stays off, the spec keeps the scene's true server count."""
    from plant.bms.emulator import TELEMETRY_EXTRA, readback_points
    from plant.bms.wiring import integration_of, write_setpoints
    from policy_artefact.plant_context import AIRFLOW, context_name

    ctx_name = context_name(AIRFLOW)

    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed, SERVICE_GRID)
    fs = sim.spec
    readback = readback_points(client.families(), case.family, fs.action_names)
    tag = secrets.token_hex(3)
    zones = [f"se-{mode[:3]}-{case.name}-{tag}-{i}".lower()[:64] for i in range(sim.n)]
    for zid, mu, psi in zip(zones, sim.mu, sim.psi, strict=True):
        client.put_zone(zid, case.family, mu, psi, auto_mu=False, integration=integration_of(sim))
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
        fallback = np.zeros(sim.n)
        responses = []
        for i, zid in enumerate(zones):
            resp = client.post_action(zid, stamp, readings[i])
            fallback[i] = resp["mode"] == "fallback"
            if k >= settle_steps:
                for why in resp.get("safety", {}).get("fallback_reasons") or ():
                    reasons[why] = reasons.get(why, 0) + 1
            responses.append(resp)
            served_ctx[i] = resp.get("derived", {}).get(ctx_name, served_ctx[i])
        if on_step is not None:
            on_step(k, sim, obs, responses)
        write_setpoints(sim, [r["setpoints"] for r in responses])
        m = sim.step()
        temps.append(m["zone_air_temperature"])
        viol.append(m["temperature_violation"])
        fb.append(fallback)
        rh.append(m["zone_relative_humidity"])
        hv.append(m["humidity_violation"])
        _energy(energy, m)
    row = stats(
        case, mode, np.array(temps), np.array(viol), np.array(fb), settle_steps, _humidity(sim, rh, hv),
        _arrays(energy),
    )  # fmt: skip
    measured = max(1, (sim.episode_steps - settle_steps) * sim.n)
    row.fallback_reasons = {why: n / measured for why, n in sorted(reasons.items())}
    row.fallback_per_zone = [float(x) for x in np.array(fb)[settle_steps:].mean(axis=0)]
    if any(x is not None for x in served_ctx):
        row.airflow_per_it_kw = {"served": served_ctx, "plant": sim.plant_context[:, 0].tolist()}
    return row


def adversarial_artefact(src: Path, dest: Path) -> None:
    """Copy of the artefact in ``src`` whose generated policy always asks for the warmest supply air and the
    lowest airflow (every other action at its mid-point): the main policy's output layer is zeroed and its
    bias generated as a constant far beyond the action range (the safety layer clamps it)."""
    import safetensors.numpy

    from policy_artefact import ManifestDraft, parse_manifest, write_artefact

    manifest = parse_manifest(json.loads((src / "manifest.json").read_text()))
    tensors = {k: v.copy() for k, v in safetensors.numpy.load_file(str(src / "hypernet.safetensors")).items()}
    spec = manifest.main_policy.spec(len(manifest.observations), len(manifest.actions))
    names = [a.name for a in manifest.actions]
    want = np.zeros(len(names))
    for j, n in enumerate(names):
        want[j] = {"supply_air_temperature_setpoint": 3.0, "airflow_fraction": -3.0}.get(n, 0.0)
    for name, a, b, _ in spec.param_slices():
        if name in ("mu.weight", "mu.bias"):
            tensors["head.weight"][a:b] = 0.0
            tensors["head.bias"][a:b] = want if name == "mu.bias" else 0.0
    doc = {k: v for k, v in manifest.to_json().items() if k not in ("files", "schema_version")}
    doc["title"] = f"ADVERSARIAL test policy (warmest supply air, lowest airflow) from {manifest.title}"
    write_artefact(dest, ManifestDraft.model_validate(doc), {"hypernet": tensors})


def evaluate(
    names: Sequence[str] | None,
    modes: Sequence[str],
    models_dir: Path,
    days: float,
    settle_steps: int,
    start_day: int,
    out_dir: Path | None,
    family: str | None = None,
) -> list[Row]:
    """Every chosen case in every mode (the fallback alone first, then a service per mode); with
    ``out_dir``, safety_eval.json and safety_eval.png there."""
    chosen = cases(names, family)
    rows: list[Row] = []
    t0 = time.monotonic()
    if "fallback" in modes:
        for c in chosen:
            rows.append(run_fallback(c, days, settle_steps, start_day))
            log.info("fallback %s: %s", c.name, summary(rows[-1]))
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
        (out_dir / "safety_eval.json").write_text(json.dumps([r.to_json() for r in rows], indent=1))
        plot(rows, out_dir / "safety_eval.png")
    return rows


def _service_runs(
    chosen: list[Case], mode: str, models: Path, tmp: Path, days: float, settle: int, start: int
) -> list[Row]:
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
                log.info("%s %s: %s", mode, c.name, summary(rows[-1]))
        finally:
            client.close()
    return rows
