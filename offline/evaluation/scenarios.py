"""Data of the figure experiments: Fig. 7 sweeps (setpoint and server units) and Fig. 8 (40-day operation
with an SLA change and a server installation, DCoPilot against DRL with a retraining window)."""

from __future__ import annotations

from typing import Any

import numpy as np

from offline.common.types import Spec
from offline.evaluation.base import Context, ThetaController
from offline.evaluation.dcopilot import artefact_thetas
from offline.evaluation.fixed_drl import train_expert
from offline.evaluation.protocol import Controller, episodes, simulate
from plant.core import STEPS_PER_DAY, DCManager
from policy_artefact import Artefact

FIG7_METHODS = ("pid", "fixed_drl", "cpn", "abl", "dcopilot")
FIG8: dict[str, Any] = {
    "start_day": 160,
    "initial": {"mu": {"server_units": 110.0}, "psi": {"temperature_setpoint": 25.0}},
    "sla_change_day": 14,
    "sla_change_psi": {"temperature_setpoint": 23.0},
    "install_day": 28,
    "install_mu": {"server_units": 145.0},
}  # the repository's plant/scenarios/paper-40-day.yaml


def fig7(ctx: Context) -> dict[str, Any]:
    """Temperature MAE/violation across setpoints (nominal servers) and server units (nominal setpoint)."""
    fam, b = ctx.fam, ctx.budget
    sp = np.linspace(fam.psi[0].low, fam.psi[0].high, b.fig7_points)
    su = np.linspace(fam.mu[0].low, fam.mu[0].high, b.fig7_points)
    mid_mu = {v.name: 0.5 * (v.low + v.high) for v in fam.mu}
    mid_psi = {v.name: 0.5 * (v.low + v.high) for v in fam.psi}
    sweeps = {
        "temperature_setpoint": [
            Spec.make(mid_mu, {**mid_psi, "temperature_setpoint": float(x)}) for x in sp
        ],
        "server_units": [Spec.make({"server_units": float(x)}, mid_psi) for x in su],
    }
    out: dict[str, Any] = {
        "x": {"temperature_setpoint": sp.tolist(), "server_units": su.tolist()},
        "methods": {},
    }
    for key in FIG7_METHODS:
        m = ctx.methods.get(key)
        if m is None:
            continue
        res = {}
        for dim, specs in sweeps.items():
            es, ed = episodes(specs, b.fig7_seeds)
            r = simulate(fam, es, ed, b.fig7_days, m.make(es))
            k = len(b.fig7_seeds)
            mae = r.temperature_mae.reshape(len(specs), k)
            vio = r.temperature_violation.reshape(len(specs), k)
            res[dim] = {
                "mae": mae.mean(1).tolist(),
                "mae_std": mae.std(1).tolist(),
                "violation": vio.mean(1).tolist(),
            }
        out["methods"][key] = {"label": m.label, **res}
    return out


def _estimate_servers(art: Artefact, obs: np.ndarray, names: list[str]) -> float:
    est = art.manifest.mu_estimator
    idle, peak = (est.idle_kw_per_unit, est.peak_kw_per_unit) if est else (0.6, 1.5)
    p_it = float(obs[names.index("it_power")])
    u = float(obs[names.index("workload_utilisation")])
    return float(np.clip(round(p_it / (idle + (peak - idle) * u)), 100.0, 150.0))


def fig8(ctx: Context) -> dict[str, Any]:
    """40-day run: DCoPilot regenerates at once (SLA) and from telemetry one step after the installation
    (servers estimated from IT power); the DRL baseline keeps its old expert for ``fig8_window_days``
    after each change, then switches to an expert trained at the new spec."""
    fam, b, art = ctx.fam, ctx.budget, ctx.artefact
    s0 = Spec.make(FIG8["initial"]["mu"], FIG8["initial"]["psi"])
    s1 = Spec.make(FIG8["initial"]["mu"], FIG8["sla_change_psi"])
    s2 = Spec.make(FIG8["install_mu"], FIG8["sla_change_psi"])
    d1, d2 = int(FIG8["sla_change_day"] * STEPS_PER_DAY), int(FIG8["install_day"] * STEPS_PER_DAY)
    w = round(b.fig8_window_days * STEPS_PER_DAY)
    scale = b.fig8_days / 40.0  # shorter test runs keep the same proportions
    d1, d2 = int(d1 * scale), int(d2 * scale)
    experts = {
        s.key(): train_expert(ctx, s, b.fig8_steps, 7300 + j)["theta"] for j, s in enumerate((s0, s1, s2))
    }

    def sla_change(sim: DCManager, ctl: Controller) -> None:
        sim.set_psi(0, s1.psi_dict)

    def install(sim: DCManager, ctl: Controller) -> None:
        sim.set_mu(0, s2.mu_dict)

    out: dict[str, Any] = {
        "days": b.fig8_days,
        "window_days": b.fig8_window_days,
        "events": {"sla_change": d1, "install": d2},
    }
    runs: dict[str, Any] = {}
    mspec = ctx.mspec()
    # DCoPilot
    est: dict[str, float] = {}

    def regen_sla(sim: DCManager, ctl: Controller) -> None:
        sla_change(sim, ctl)
        ctl.set_spec(0, s1)

    def regen_mu(sim: DCManager, ctl: Controller) -> None:
        n = _estimate_servers(art, sim.physical_obs()[0], fam.obs_names)
        est["servers"] = n
        ctl.set_spec(0, Spec.make({"server_units": n}, s1.psi_dict))

    ctl = ThetaController(fam, art.spec, [s0], lambda ss: artefact_thetas(art, ss))
    ev = [(d1, 0, regen_sla), (d2, 0, install), (d2 + 1, 0, regen_mu)]
    runs["dcopilot"] = simulate(fam, [s0], [0], b.fig8_days, ctl, ev, trace=True, start_day=FIG8["start_day"])
    # DRL with a retraining window
    ctl2 = ThetaController(fam, mspec, [s0], lambda ss: np.stack([experts[s.key()] for s in ss]))
    ev2 = [
        (d1, 0, sla_change),
        (d1 + w, 0, lambda sim, c: c.set_spec(0, s1)),
        (d2, 0, install),
        (d2 + w, 0, lambda sim, c: c.set_spec(0, s2)),
    ]
    runs["retrain"] = simulate(
        fam, [s0], [0], b.fig8_days, ctl2, ev2, trace=True, start_day=FIG8["start_day"]
    )
    for k, r in runs.items():
        assert r.traces is not None
        tr = r.traces
        out[k] = {
            "temperature": np.round(tr["zone_air_temperature"][:, 0], 3).tolist(),
            "violation": np.round(tr["temperature_violation"][:, 0], 4).tolist(),
            "pue": np.round(tr["pue"][:, 0], 4).tolist(),
            "mean_violation": float(r.temperature_violation[0]),
            "hvac_energy": float(r.hvac_energy[0]),
        }
    sp = np.full(len(out["dcopilot"]["temperature"]), FIG8["initial"]["psi"]["temperature_setpoint"])
    sp[d1:] = FIG8["sla_change_psi"]["temperature_setpoint"]
    out["setpoint"] = sp.tolist()
    out["estimated_servers"] = est.get("servers")
    out["expert_steps"] = b.fig8_steps
    return out


FIG10_SERVERS = (100.0, 115.0, 135.0, 150.0)  # the paper's 100/115/135/185; 185 is outside our envelope
FIG10_METHODS = ("pid", "fixed_drl", "cpn", "maml", "pearl", "dcopilot", "mpc")


def fig10(ctx: Context) -> dict[str, Any]:
    """24 h at a 22 C SLA with server installations every 6 h (100 -> 115 -> 135 -> 150), deployed zero-shot:
    spec-conditioned methods get the server count estimated from telemetry one step after each change."""
    fam, art = ctx.fam, ctx.artefact
    psi = {**{v.name: 0.5 * (v.low + v.high) for v in fam.psi}, "temperature_setpoint": 22.0}
    specs = [Spec.make({"server_units": n}, psi) for n in FIG10_SERVERS]
    seg = STEPS_PER_DAY // len(specs)
    out: dict[str, Any] = {"servers": list(FIG10_SERVERS), "segment_steps": seg, "methods": {}}
    for key in FIG10_METHODS:
        m = ctx.methods.get(key)
        if m is None:
            continue
        events = []
        for j, s in enumerate(specs[1:], start=1):

            def install(sim: DCManager, ctl: Controller, s: Spec = s) -> None:
                sim.set_mu(0, s.mu_dict)

            def regen(sim: DCManager, ctl: Controller) -> None:
                n = _estimate_servers(art, sim.physical_obs()[0], fam.obs_names)
                ctl.set_spec(0, Spec.make({"server_units": n}, psi))

            events += [(j * seg, 0, install), (j * seg + 1, 0, regen)]
        r = simulate(
            fam, [specs[0]], [0], 1.0, m.make([specs[0]]), events, trace=True, start_day=FIG8["start_day"]
        )
        assert r.traces is not None
        tr = r.traces
        out["methods"][key] = {
            "label": m.label,
            "it_power": np.round(tr["it_power"][:, 0], 2).tolist(),
            "total_power": np.round(tr["it_power"][:, 0] + tr["hvac_power"][:, 0], 2).tolist(),
            "temperature": np.round(tr["zone_air_temperature"][:, 0], 3).tolist(),
            "mean_violation": float(r.temperature_violation[0]),
            "hvac_energy": float(r.hvac_energy[0]),
        }
    return out
