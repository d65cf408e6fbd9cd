"""Per-spec expert (oracle): a PPO expert trained at each of the first ``budget.oracle_specs`` held-out specs
itself (same reward form and PPO settings as the build's experts) — the learned upper bound that needs
retraining for every new spec."""

from __future__ import annotations

import numpy as np

from offline.evaluation.base import Context, Method, ThetaController
from offline.evaluation.fixed_drl import train_expert

SEED = 7200


def prepare(ctx: Context) -> Method:
    specs = ctx.specs[: ctx.budget.oracle_specs]
    experts = [train_expert(ctx, s, ctx.budget.oracle_steps, SEED + j) for j, s in enumerate(specs)]
    table = {s.key(): e["theta"] for s, e in zip(specs, experts, strict=True)}
    return Method(
        key="oracle",
        label="Per-spec expert (oracle)",
        make=lambda env_specs: ThetaController(
            ctx.fam, ctx.mspec(), env_specs, lambda ss: np.stack([table[s.key()] for s in ss])
        ),
        info={
            "n_specs": len(specs),
            "steps": ctx.budget.oracle_steps,
            "train_s": float(sum(e["train_s"] for e in experts)),
            "build_expert_steps": ctx.cfg.experts.total_steps,
        },
        specs=specs,
        zero_shot=False,
    )
