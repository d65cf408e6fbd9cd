"""Held-out evaluation: hypernetwork-generated policies, the CPN, a random policy and retrained experts at
interior specs that are not on the training grid, all on identical episodes (same workload/weather seeds).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from offline.common.config import BuildConfig
from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.stages.distill import Distilled, DistilledModel, spec_bounds
from offline.stages.simulate import EpisodeResult, MetricRow, Policy, run_episodes, spec_row
from offline.stages.train import PPOResult
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import normalise_spec

# A policy to evaluate: ``env_spec_index (n_envs,) -> policy`` for a vec env whose env i runs that spec.
PolicyFactory = Callable[[np.ndarray], Policy]


def hyper_thetas(
    state: Mapping[str, np.ndarray],
    cfg_h: Mapping[str, Any],
    mspec: MainPolicySpec,
    n_mu: int,
    n_psi: int,
    e_n: np.ndarray,
) -> np.ndarray:
    """The main-policy thetas the hypernetwork ``state`` generates at the normalised specs ``e_n``."""
    import torch

    from offline.common.hypernet import HyperNetwork

    net = HyperNetwork(n_mu, n_psi, mspec, embed_dim=int(cfg_h["embed_dim"]), hidden=tuple(cfg_h["hidden"]))
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in state.items()})
    with torch.no_grad():
        t = torch.from_numpy(np.asarray(e_n, dtype=np.float32))
        return net(t[:, :n_mu], t[:, n_mu:]).numpy()


def cpn_policy(
    state: Mapping[str, np.ndarray],
    cfg_c: Mapping[str, Any],
    n_mu: int,
    n_psi: int,
    obs_dim: int,
    act_dim: int,
    e_n_per_env: np.ndarray,
) -> Policy:
    """The CPN ``state`` as a vec-env policy whose env i is conditioned on ``e_n_per_env[i]``."""
    import torch

    from offline.common.hypernet import ConditionalPolicyNetwork

    net = ConditionalPolicyNetwork(n_mu, n_psi, obs_dim, act_dim, hidden=tuple(cfg_c["hidden"]))
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in state.items()})
    e = torch.from_numpy(np.asarray(e_n_per_env, dtype=np.float32))

    def f(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            mean, _ = net(e[:, :n_mu], e[:, n_mu:], torch.from_numpy(np.asarray(obs, dtype=np.float32)))
        return np.clip(mean.numpy(), -1.0, 1.0)

    return f


def theta_factory(thetas: np.ndarray, mspec: MainPolicySpec) -> PolicyFactory:
    """Spec i runs the flat main policy ``thetas[i]`` (experts, generated policies)."""
    return lambda which: theta_policy(thetas, which, mspec)


def random_factory(act_dim: int, seed: int = 0) -> PolicyFactory:
    """Uniform random normalised actions (the floor every learnt policy must beat)."""

    def make(which: np.ndarray) -> Policy:
        rng = np.random.default_rng(seed)
        return lambda obs: rng.uniform(-1, 1, size=(obs.shape[0], act_dim)).astype(np.float32)

    return make


def _summ(res: EpisodeResult, n_specs: int, n_ep: int, ew: float, ww: float) -> list[MetricRow]:
    """Per-spec means over its episodes."""
    out = []
    for s in range(n_specs):
        out.append(spec_row([res.row(s * n_ep + j, ew, ww) for j in range(n_ep)]))
    return out


def evaluate_policies(
    family: FamilySpec,
    specs: Sequence[Spec],
    policies: Mapping[str, PolicyFactory],
    cfg: BuildConfig,
    n_ep: int = 2,
) -> dict[str, list[MetricRow]]:
    """Per-spec metrics of every policy; every policy sees the same ``n_ep`` episodes per spec, on the
    build's reference plant ``env.plants[0]`` (the family's nominal scene, or a site build's scene)."""
    ew, ww = cfg.objective.energy_weight, cfg.objective.water_weight
    seed = cfg.env.eval_seed + 500
    days = float(cfg.env.eval_days)
    env_specs = [s for s in specs for _ in range(n_ep)]
    env_which = np.repeat(np.arange(len(specs)), n_ep)
    env_seeds = [seed + j for _ in specs for j in range(n_ep)]
    out = {}
    for name, factory in policies.items():
        res, _ = run_episodes(
            family, env_specs, factory(env_which), seed, days, env_seeds=env_seeds, plants=cfg.env.plants[:1]
        )
        out[name] = _summ(res, len(specs), n_ep, ew, ww)
    return out


def aggregate(rows: Sequence[MetricRow]) -> dict[str, float]:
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
    pol_rows: Sequence[Mapping[str, Any]], exp_rows: Sequence[Mapping[str, Any]], objective: str
) -> dict[str, Any]:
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


def distilled_policies(
    fam: FamilySpec,
    hyper: Sequence[DistilledModel],
    cpn: Sequence[DistilledModel],
    mspec: MainPolicySpec,
    e_n: np.ndarray,
) -> dict[str, PolicyFactory]:
    """Every distillation seed's hypernetwork (``hyper_s<seed>``) and CPN (``cpn_s<seed>``) at ``e_n``."""
    n_mu, n_psi = len(fam.mu), len(fam.psi)
    pols: dict[str, PolicyFactory] = {}
    for r in hyper:
        pols[f"hyper_s{r.seed}"] = theta_factory(
            hyper_thetas(r.state, r.config, mspec, n_mu, n_psi, e_n), mspec
        )
    for r in cpn:

        def factory(which: np.ndarray, r: DistilledModel = r) -> Policy:
            return cpn_policy(
                r.state, r.config, n_mu, n_psi, len(fam.observations), len(fam.actions), e_n[which]
            )

        pols[f"cpn_s{r.seed}"] = factory
    return pols


_OVER_SEEDS = (
    ("mean_temperature_violation", np.mean),
    ("worst_temperature_violation", np.max),
    ("mean_humidity_violation", np.mean),
    ("worst_humidity_violation", np.max),
    ("mean_temperature_mae", np.mean),
    ("mean_pue", np.mean),
    ("mean_wue", np.mean),
)


def heldout_evaluation(
    fam: FamilySpec,
    cfg: BuildConfig,
    heldout: Sequence[Spec],
    oracle: Sequence[PPOResult],
    distilled: Distilled,
    mspec: MainPolicySpec,
) -> dict[str, Any]:
    """``evaluation.json``: every distilled model and a random policy at the held-out specs, and the gaps
    to the experts retrained at the first ``len(oracle)`` of them."""
    hyper, cpn = distilled.hyper, distilled.cpn
    low, high = spec_bounds(fam)
    e_n = normalise_spec(np.stack([s.vector() for s in heldout]), low, high)
    pols = {**distilled_policies(fam, hyper, cpn, mspec, e_n), "random": random_factory(len(fam.actions))}
    rows = evaluate_policies(fam, heldout, pols, cfg)
    summary: dict[str, Any] = {k: aggregate(v) for k, v in rows.items()}
    out: dict[str, Any] = {
        "heldout_specs": [s.as_dict() for s in heldout],
        "per_spec": rows,
        "summary": summary,
    }
    for kind in ("hyper", "cpn"):
        ks = [k for k in rows if k.startswith(kind + "_")]
        summary[f"{kind}_over_seeds"] = {
            **{m: float(fn([summary[k][m] for k in ks])) for m, fn in _OVER_SEEDS},
            "seeds": len(ks),
        }
    if oracle:
        n = len(oracle)
        sub = {
            "expert": theta_factory(np.stack([e.theta for e in oracle]), mspec),
            **distilled_policies(fam, hyper, cpn, mspec, e_n[:n]),
        }
        srows = evaluate_policies(fam, heldout[:n], sub, cfg)
        obj = fam.objective if fam.objective in ("energy", "water") else "objective"
        out["vs_retrained_expert"] = {
            "n_specs": n,
            "expert": aggregate(srows["expert"]),
            "expert_per_spec": srows["expert"],
            **{k: versus_expert(v, srows["expert"], obj) for k, v in srows.items() if k != "expert"},
        }
    return out
