"""Piecewise reward (paper section V-D1): a separate reward form per specification instead of one family form.

For each spec of the small grid (and the validation specs) the grammar proposer samples
``budget.piecewise_candidates`` forms with a spec-specific seed; each is trained briefly at that spec only and
the best (``offline.reward.candidates.fitness_of`` on that spec) becomes the spec's own reward. Experts are
trained per spec with their own forms, rolled out, and distilled into a hypernetwork with the pipeline's
functions (``collect_pool``, ``distill.train_model``, ``run_dagger``) at the same small budget as
``ablation.prepare_small`` (the unified-form partner of Fig. 11).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from offline.common.timing import Timer
from offline.common.types import Spec, make_grid, random_interior
from offline.evaluation.ablation import small_cfg
from offline.evaluation.base import Context, Method, ThetaController, cached, ppo_task
from offline.stages.dagger import DaggerInputs
from offline.stages.distill import DistillData, DistillTask, spec_bounds
from policy_artefact.numpy_runtime import normalise_spec


def _select_form(ctx: Context, spec: Spec, j: int) -> dict[str, Any]:
    from offline.reward.candidates import SpecScore, fitness_of
    from offline.reward.grammar import GrammarProposer
    from offline.stages.train import train_ppo

    b, cfg = ctx.budget, ctx.cfg
    cands = GrammarProposer(ctx.fam, seed=5000 + j).propose(b.piecewise_candidates, [], 0)
    best: dict[str, Any] | None = None
    for k, c in enumerate(cands):
        ev = train_ppo(ppo_task(ctx, spec, c.source, b.evo_steps, 8000 + 10 * j + k)).eval
        sc = SpecScore(
            spec=spec.as_dict(),
            **{
                f: ev[f]
                for f in (
                    "temperature_violation",
                    "humidity_violation",
                    "objective",
                    "hvac_energy",
                    "water",
                    "pue",
                    "wue",
                )
            },
            sla_met=bool(ev["sla_met"]),
        )
        fit, _ = fitness_of([sc], cfg.sla.temperature_tolerance, cfg.sla.humidity_tolerance)
        if best is None or fit > best["fitness"]:
            best = {"source": c.source, "fitness": fit}
    assert best is not None
    return best


def build(ctx: Context) -> dict[str, Any]:
    from offline.executors import make_executor
    from offline.stages import distill as distill_stage
    from offline.stages.dagger import run_dagger
    from offline.stages.rollouts import collect_pool
    from offline.stages.train import train_ppo

    fam, b = ctx.fam, ctx.budget
    cfg = small_cfg(ctx, ctx.reward_source)
    seed = cfg.seed
    grid = make_grid(fam, *b.small_grid)
    val = random_interior(fam, cfg.distill.val_specs, cfg.distill.val_seed, grid)
    specs = [*grid, *val]
    forms = [_select_form(ctx, s, j) for j, s in enumerate(specs)]
    experts = [
        train_ppo(ppo_task(ctx, s, f["source"], b.small_expert_steps, seed * 10000 + i))
        for i, (s, f) in enumerate(zip(specs, forms, strict=True))
    ]
    mspec = ctx.mspec()
    thetas = np.stack([e.theta for e in experts[: len(grid)]])
    v_thetas = np.stack([e.theta for e in experts[len(grid) :]])
    ro = cfg.rollouts
    pool = collect_pool(fam, grid, thetas, mspec, ro, seed=seed * 100 + 10)
    vpool = collect_pool(fam, val, v_thetas, mspec, ro, seed=seed * 100 + 60, noises=[0.0, max(ro.noise_std)])
    data = DistillData.of(fam, pool, vpool, cfg.distill)
    hyp = distill_stage.train_model(DistillTask(data, "hyper", 0))
    ex = make_executor("serial")
    try:
        inputs = DaggerInputs(grid, thetas, mspec, data, ro, seed * 100 + 30)
        hyp = run_dagger(fam, inputs, [hyp], ex, Timer(), log=ctx.log)[0]
    finally:
        ex.close()
    return {
        "state": hyp.state,
        "config": hyp.config,
        "curves": hyp.curves,
        "forms": [{"spec": s.key(), **f} for s, f in zip(specs, forms, strict=True)],
        "expert_eval": [e.eval for e in experts],
        "distinct_forms": len({f["source"] for f in forms}),
    }


def prepare(ctx: Context) -> Method:
    from offline.stages.evaluate import hyper_thetas

    b = ctx.budget
    key = {
        k: getattr(b, k)
        for k in (
            "small_grid",
            "small_expert_steps",
            "small_epochs",
            "small_val_specs",
            "small_dagger_rounds",
            "evo_steps",
            "piecewise_candidates",
        )
    }
    res = cached(ctx, "piecewise_build", {**key, "ppo": ctx.cfg.experts.ppo.model_dump()}, lambda: build(ctx))
    low, high = spec_bounds(ctx.fam)
    n_mu, n_psi = len(ctx.fam.mu), len(ctx.fam.psi)
    mspec = ctx.mspec()

    def thetas_for(specs: Sequence[Spec]) -> np.ndarray:
        e_n = normalise_spec(np.stack([s.vector() for s in specs]), low, high)
        return hyper_thetas(res["state"], res["config"], mspec, n_mu, n_psi, e_n)

    return Method(
        key="piecewise",
        label="Piecewise reward (small build)",
        make=lambda specs: ThetaController(ctx.fam, mspec, specs, thetas_for),
        info={
            "budget": key,
            "distinct_forms": res["distinct_forms"],
            "forms": res["forms"],
            "curves": res["curves"],
        },
    )
