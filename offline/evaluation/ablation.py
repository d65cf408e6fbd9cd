"""Reward-form ablations through the offline pipeline's own functions, at a reduced ("small") budget.

- ABL (w/o bound): reward evolution (``offline.stages.reward_evolution.evolve``) with
  ``reward.scoring=interior`` — candidates scored on random interior specs instead of the boundary set —
  then a small offline build (``offline.pipeline.build_family`` with ``reward.fixed_source``) from the
  selected form.
- DCoPilot (small): the same evolution budget with ``reward.scoring=boundary`` and the same small build;
  the equal-budget partner of ABL (and of the piecewise ablation, Fig. 11).
- Evolution curves (Fig. 11): per-iteration best candidate of each scoring mode over several reward seeds;
  the interior-scored bests are re-scored on the boundary set (the stress test both are judged on).

The reduced budgets (``Budget.evo_*``, ``Budget.small_*``) are recorded in each method's info.
"""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import BuildConfig
from offline.common.timing import Timer
from offline.common.types import Spec, boundary_set
from offline.evaluation.base import Context, Method, cached, ppo_task
from offline.evaluation.dcopilot import method_from_artefact
from offline.stages.train import ScoredRow

SERIAL = {"kind": "serial", "workers": 1, "address": None}


def evo_cfg(ctx: Context, scoring: str, seed: int) -> BuildConfig:
    """The build's configuration with the reduced reward-evolution budget and ``scoring``."""
    b = ctx.budget
    reward = {
        "scoring": scoring,
        "seed": int(seed),
        "iterations": b.evo_iterations,
        "candidates": b.evo_candidates,
        "train_steps": b.evo_steps,
        "proposer": "grammar",
        "fixed_source": None,
    }
    return ctx.cfg.updated(reward=reward, executor=SERIAL)


def evolve_form(ctx: Context, scoring: str, seed: int) -> dict[str, Any]:
    """Reward evolution at the reduced budget (cached): selected form, history and scoring specs."""
    from offline.executors import make_executor
    from offline.stages.reward_evolution import evolve

    cfg = evo_cfg(ctx, scoring, seed)

    def run() -> dict[str, Any]:
        ex = make_executor("serial")
        try:
            evo = evolve(ctx.fam, cfg, ex, Timer(), log=ctx.log)
        finally:
            ex.close()
        d = evo.as_dict()
        return {k: d[k] for k in ("selected", "history", "scoring", "scoring_specs")}

    key = {"reward": cfg.reward.model_dump(), "ppo": cfg.experts.model_dump()}
    return cached(ctx, f"evolution_{scoring}_s{seed}", key, run)


def small_cfg(ctx: Context, source: str) -> BuildConfig:
    """The build's configuration at the reduced ("small") build budget with the reward form fixed."""
    b = ctx.budget
    return ctx.cfg.updated(
        grid={"n_mu": b.small_grid[0], "n_psi": b.small_grid[1]},
        reward={"fixed_source": source},
        experts={
            "total_steps": b.small_expert_steps,
            "retries": 0,
            "distil_failed": True,
            "baseline_search": {"levels": 3, "refine": 0, "episodes": 1},
        },
        rollouts={"seeds": 1, "days": 1},
        distill={
            "seeds": [0],
            "epochs": b.small_epochs,
            "val_specs": b.small_val_specs,
            "dagger_rounds": b.small_dagger_rounds,
            "dagger_epochs": max(2, min(ctx.cfg.distill.dagger_epochs, b.small_epochs // 3)),
        },
        evaluation={"heldout_specs": 1, "retrain_experts": 0},
        executor=SERIAL,
    )


def read_curves(path: Path) -> list[dict[str, float]]:
    if not path.exists():
        return []
    with open(path) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def small_build(ctx: Context, source: str, tag: str) -> dict[str, Any]:
    """A reduced offline build from ``source`` (cached); returns the artefact folder and its curves."""
    from offline.pipeline import build_family

    cfg = small_cfg(ctx, source)

    def run() -> dict[str, Any]:
        key = hashlib.sha256(source.encode()).hexdigest()[:10]
        out = ctx.cache / f"{tag}_{key}" / "artefact"
        work = ctx.cache / f"{tag}_{key}" / "work"
        res = build_family(
            ctx.fam.name, cfg, out_dir=out, work_dir=work, log=ctx.log, command=f"evaluation {tag}"
        )
        return {
            "artefact": str(out),
            "curves_hyper": read_curves(work / "curves_hyper.csv"),
            "curves_cpn": read_curves(work / "curves_cpn.csv"),
            "failed_experts": res.failed_experts,
            "timings": res.timings,
        }

    key = {
        "src": source,
        "grid": cfg.grid.model_dump(),
        "b": cfg.experts.model_dump(),
        "d": cfg.distill.model_dump(),
    }
    return cached(ctx, f"small_build_{tag}", key, run)


def _method(ctx: Context, scoring: str, key: str, label: str) -> Method:
    from policy_artefact import load_artefact

    seed = ctx.cfg.reward.seed
    evo = evolve_form(ctx, scoring, seed)
    src = evo["selected"]["source"]
    build = small_build(ctx, src, key)
    m = method_from_artefact(ctx, load_artefact(build["artefact"]), key, label)
    m.info.update(
        reward_form=src,
        reward_fitness=evo["selected"].get("fitness"),
        scoring=scoring,
        same_form_as_committed=src.strip() == (ctx.reward_source or "").strip(),
        evolution_budget={
            k: getattr(ctx.budget, k) for k in ("evo_iterations", "evo_candidates", "evo_steps")
        },
        build_budget={
            k: getattr(ctx.budget, k) for k in ("small_grid", "small_expert_steps", "small_epochs")
        },
        failed_experts=build["failed_experts"],
    )
    return m


def prepare_abl(ctx: Context) -> Method:
    return _method(ctx, "interior", "abl", "ABL (w/o bound)")


def prepare_small(ctx: Context) -> Method:
    return _method(ctx, "boundary", "dcopilot_small", "DCoPilot (small build)")


def evolution_curves(ctx: Context) -> dict[str, Any]:
    """Per-iteration best-so-far violation/objective for both scoring modes and every Fig. 11 seed."""
    from offline.stages.train import train_ppo

    bset = boundary_set(ctx.fam)
    out: dict[str, Any] = {"boundary": [], "interior": [], "interior_on_boundary": []}
    for seed in ctx.budget.fig11_seeds:
        for mode in ("boundary", "interior"):
            evo = evolve_form(ctx, mode, seed)
            curve, best = [], None
            iters = sorted({h["iteration"] for h in evo["history"]})
            for it in iters:
                cand = [h for h in evo["history"] if h["iteration"] == it]
                top = max(cand, key=lambda h: h["fitness"])
                if best is None or top["fitness"] > best["fitness"]:
                    best = top
                sc = best["scores"]
                curve.append(
                    {
                        "iteration": it + 1,
                        "violation": float(
                            np.mean([s["temperature_violation"] + s["humidity_violation"] for s in sc])
                        ),
                        "objective": float(np.mean([s["objective"] for s in sc])),
                        "source": best["source"],
                    }
                )
            out[mode].append({"seed": seed, "curve": curve})
            if mode == "interior":
                rescored = []
                for c in curve:

                    def score(src: str = c["source"], seed: int = seed) -> list[ScoredRow]:
                        tasks = [
                            ppo_task(ctx, s, src, ctx.budget.evo_steps, 9100 + seed * 10 + j)
                            for j, s in enumerate(bset)
                        ]
                        return [train_ppo(t).eval for t in tasks]

                    ev = cached(
                        ctx,
                        "boundary_rescore",
                        {"src": c["source"], "steps": ctx.budget.evo_steps, "seed": seed},
                        score,
                    )
                    rescored.append(
                        {
                            "iteration": c["iteration"],
                            "violation": float(
                                np.mean([e["temperature_violation"] + e["humidity_violation"] for e in ev])
                            ),
                            "objective": float(np.mean([e["objective"] for e in ev])),
                        }
                    )
                out["interior_on_boundary"].append({"seed": seed, "curve": rescored})
    out["boundary_specs"] = [Spec.as_dict(s) for s in bset]
    return out
