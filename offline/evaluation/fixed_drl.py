"""Fixed DRL (the paper's EvoReward analogue without retraining): ONE PPO expert trained at the nominal spec
(the envelope centre) with the artefact's selected reward form and the build's PPO settings, then applied
unchanged at every spec."""

from __future__ import annotations

from typing import Any

import numpy as np

from offline.common.types import Spec
from offline.evaluation.base import Context, Method, ThetaController, cached, nominal_spec, ppo_task

SEED = 7100


def train_expert(ctx: Context, spec: Spec, steps: int, seed: int) -> dict[str, Any]:
    """One PPO expert at ``spec`` (cached); returns theta, its own evaluation and timing."""
    from offline.stages.train import train_ppo

    task = ppo_task(ctx, spec, ctx.reward_source, steps, seed)
    key = {
        "spec": spec.as_dict(),
        "src": ctx.reward_source,
        "steps": steps,
        "seed": seed,
        "ppo": task.ppo.model_dump(),
    }

    def run() -> dict[str, Any]:
        r = train_ppo(task)
        return {"theta": r.theta, "eval": r.eval, "train_s": r.train_s, "steps": steps, "seed": seed}

    return cached(ctx, "expert", key, run)


def prepare(ctx: Context) -> Method:
    spec = nominal_spec(ctx.fam)
    r = train_expert(ctx, spec, ctx.budget.fixed_drl_steps, SEED)
    theta = r["theta"]
    return Method(
        key="fixed_drl",
        label="Fixed DRL (one spec)",
        make=lambda specs: ThetaController(
            ctx.fam, ctx.mspec(), specs, lambda ss: np.repeat(theta[None], len(ss), axis=0)
        ),
        info={
            "nominal_spec": spec.as_dict(),
            "steps": r["steps"],
            "train_s": r["train_s"],
            "seed": SEED,
            "own_eval": r["eval"],
        },
    )
