"""DAgger refits of the distilled models (issue 3's feasibility study: state coverage is what makes a
distilled policy generalise).

Each round rolls out every distilled model at the training specs (its own actions executed, plus action
noise), labels the visited states with the expert's clean action, adds them to the model's pool and
refits the model from its current weights with early stopping on the same validation pool. The
hypernetwork and the CPN get the same treatment, so the comparison between them stays fair.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.executors import Executor
from offline.stages import distill as distill_stage
from offline.stages.evaluate import cpn_policy, hyper_thetas
from offline.stages.rollouts import collect_pool, merge_pools
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec


def _executing(fam: FamilySpec, r: Mapping[str, Any], mspec: MainPolicySpec, e_n: np.ndarray):
    n_mu, n_psi = len(fam.mu), len(fam.psi)
    if r["kind"] == "hyper":
        th = hyper_thetas(r["state"], r["config"], mspec, n_mu, n_psi, e_n)
        return lambda which: theta_policy(th, which, mspec)
    return lambda which: cpn_policy(
        r["state"], r["config"], n_mu, n_psi, len(fam.observations), len(fam.actions), e_n[which]
    )


def dagger_round(
    fam: FamilySpec,
    cfg: Mapping[str, Any],
    specs: Sequence[Spec],
    thetas: np.ndarray,
    mspec: MainPolicySpec,
    models: Sequence[dict[str, Any]],
    pools: Sequence[dict[str, np.ndarray]],
    base: Mapping[str, Any],
    low: np.ndarray,
    high: np.ndarray,
    rnd: int,
    seed: int,
) -> tuple[list[dict[str, np.ndarray]], list[dict[str, Any]]]:
    """Roll out ``models`` (one DAgger round); returns the grown pools and the refit work items."""
    dc = cfg["distill"]
    e_n = 2.0 * (np.stack([s.vector() for s in specs]) - low) / (high - low) - 1.0
    noises = [float(x) for x in dc.get("dagger_noise", [0.0, 0.15])]
    new_pools, items = [], []
    for j, (r, pool) in enumerate(zip(models, pools, strict=True)):
        extra = collect_pool(
            fam,
            specs,
            thetas,
            mspec,
            cfg,
            seed=seed + 1000 * rnd + j,
            executing=_executing(fam, r, mspec, e_n),
            noises=noises,
        )
        grown = merge_pools(pool, extra)
        new_pools.append(grown)
        items.append(
            {
                **base,
                "pool": grown,
                "kind": r["kind"],
                "seed": r["seed"],
                "init_state": r["state"],
                "epochs": int(dc.get("dagger_epochs", 40)),
                "epoch0": r["epochs_run"],
                "round": rnd,
                "lr_scale": 0.5,
            }
        )
    return new_pools, items


def merge_results(old: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    """The refit's weights with the curves of both rounds."""
    out = dict(new)
    out["curves"] = [*old["curves"], *new["curves"]]
    out["train_s"] = old["train_s"] + new["train_s"]
    out["pre_dagger_best_val_nll"] = old.get("pre_dagger_best_val_nll", old["best_val_nll"])
    return out


def run_dagger(
    fam: FamilySpec,
    cfg: Mapping[str, Any],
    specs: Sequence[Spec],
    thetas: np.ndarray,
    mspec: MainPolicySpec,
    models: list[dict[str, Any]],
    pool: dict[str, np.ndarray],
    base: Mapping[str, Any],
    low: np.ndarray,
    high: np.ndarray,
    executor: Executor,
    timer,
    seed: int,
    log=print,
) -> list[dict[str, Any]]:
    pools = [pool] * len(models)
    for rnd in range(1, int(cfg["distill"].get("dagger_rounds", 0)) + 1):
        with timer.stage("policy rollout"):
            pools, items = dagger_round(
                fam, cfg, specs, thetas, mspec, models, pools, base, low, high, rnd, seed
            )
        refits: list[dict[str, Any] | None] = [None] * len(items)
        for kind, stage in (("hyper", "hypernetwork training"), ("cpn", "CPN training")):
            idx = [i for i, it in enumerate(items) if it["kind"] == kind]
            with timer.stage(stage):
                done = executor.map(
                    distill_stage.train_model, [items[i] for i in idx], f"DAgger {kind} {rnd}"
                )
            for i, r in zip(idx, done, strict=True):
                refits[i] = r
        models = [merge_results(o, n) for o, n in zip(models, refits, strict=True)]
        log(f"[{fam.name}] DAgger round {rnd}: pools grown to {len(pools[0]['obs'])} samples")
    return models
