"""Held-out evaluation: hypernetwork-generated policies, the CPN, a random policy and retrained experts at
interior specs that are not on the training grid, all on identical episodes (same workload/weather seeds).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.stages.simulate import EpisodeResult, run_episodes
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec


def hyper_thetas(
    state: Mapping[str, np.ndarray], cfg_h: Mapping[str, Any], mspec, n_mu, n_psi, e_n
) -> np.ndarray:
    import torch

    from offline.common.hypernet import HyperNetwork

    net = HyperNetwork(n_mu, n_psi, mspec, embed_dim=int(cfg_h["embed_dim"]), hidden=tuple(cfg_h["hidden"]))
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in state.items()})
    with torch.no_grad():
        t = torch.from_numpy(np.asarray(e_n, dtype=np.float32))
        return net(t[:, :n_mu], t[:, n_mu:]).numpy()


def cpn_policy(state, cfg_c, n_mu, n_psi, obs_dim, act_dim, e_n_per_env):
    import torch

    from offline.common.hypernet import ConditionalPolicyNetwork

    net = ConditionalPolicyNetwork(n_mu, n_psi, obs_dim, act_dim, hidden=tuple(cfg_c["hidden"]))
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in state.items()})
    e = torch.from_numpy(np.asarray(e_n_per_env, dtype=np.float32))

    def f(obs):
        with torch.no_grad():
            mean, _ = net(e[:, :n_mu], e[:, n_mu:], torch.from_numpy(np.asarray(obs, dtype=np.float32)))
        return np.clip(mean.numpy(), -1.0, 1.0)

    return f


def _summ(res: EpisodeResult, n_specs: int, n_ep: int, ew: float, ww: float) -> list[dict[str, float]]:
    """Per-spec means over its episodes."""
    out = []
    for s in range(n_specs):
        rows = [res.row(s * n_ep + j, ew, ww) for j in range(n_ep)]
        d = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
        d["max_temperature_violation"] = float(max(r["max_temperature_violation"] for r in rows))
        out.append(d)
    return out


def evaluate_policies(
    family: FamilySpec,
    specs: Sequence[Spec],
    policies: Mapping[str, Any],
    cfg: Mapping[str, Any],
    n_ep: int = 2,
) -> dict[str, list[dict[str, float]]]:
    """``policies``: name -> ("theta", thetas (n_specs, P), mspec) | ("fn", factory(env_e_n) -> policy)
    | ("random", None). Every policy sees the same ``n_ep`` episodes per spec."""
    ew, ww = float(cfg["objective"]["energy_weight"]), float(cfg["objective"]["water_weight"])
    seed = int(cfg["env"]["eval_seed"]) + 500
    days = float(cfg["env"]["eval_days"])
    env_specs = [s for s in specs for _ in range(n_ep)]
    env_which = np.repeat(np.arange(len(specs)), n_ep)
    env_seeds = [seed + j for _ in specs for j in range(n_ep)]
    out = {}
    for name, (kind, obj, *rest) in policies.items():
        if kind == "theta":
            pol = theta_policy(obj, env_which, rest[0])
        elif kind == "fn":
            pol = obj(env_which)
        elif kind == "random":
            rng = np.random.default_rng(0)
            d = len(family.actions)

            def pol(obs, rng=rng, d=d):
                return rng.uniform(-1, 1, size=(obs.shape[0], d)).astype(np.float32)
        else:
            raise ValueError(kind)
        res, _ = run_episodes(family, env_specs, pol, seed, days, env_seeds=env_seeds)
        out[name] = _summ(res, len(specs), n_ep, ew, ww)
    return out


def aggregate(rows: Sequence[Mapping[str, float]]) -> dict[str, float]:
    tv = np.array([r["temperature_violation"] for r in rows])
    hv = np.array([r["humidity_violation"] for r in rows])
    return {
        "mean_temperature_violation": float(tv.mean()),
        "worst_temperature_violation": float(tv.max()),
        "mean_humidity_violation": float(hv.mean()),
        "worst_humidity_violation": float(hv.max()),
        "mean_temperature_mae": float(np.mean([r["temperature_mae"] for r in rows])),
        "mean_objective": float(np.mean([r["objective"] for r in rows])),
        "mean_hvac_energy": float(np.mean([r["hvac_energy"] for r in rows])),
        "mean_water": float(np.mean([r["water"] for r in rows])),
        "mean_pue": float(np.mean([r["pue"] for r in rows])),
        "mean_wue": float(np.mean([r["wue"] for r in rows])),
    }


def versus_expert(
    pol_rows: Sequence[Mapping[str, float]], exp_rows: Sequence[Mapping[str, float]], objective: str
) -> dict[str, float]:
    """Gaps to the retrained experts on the same specs; the objective is HVAC energy (o1) or water (o2)."""
    key = {"energy": "hvac_energy", "water": "water"}.get(objective, "objective")
    dv = [
        p["temperature_violation"] - e["temperature_violation"]
        for p, e in zip(pol_rows, exp_rows, strict=True)
    ]
    rel = [(p[key] - e[key]) / max(abs(e[key]), 1e-9) for p, e in zip(pol_rows, exp_rows, strict=True)]
    return {
        "objective_metric": key,
        "mean_violation_gap": float(np.mean(dv)),
        "worst_violation_gap": float(np.max(dv)),
        "mean_objective_gap_rel": float(np.mean(rel)),
        "worst_objective_gap_rel": float(np.max(rel)),
    }


def main_spec_of(family: FamilySpec, hidden) -> MainPolicySpec:
    return MainPolicySpec(len(family.observations), len(family.actions), tuple(int(h) for h in hidden))
