"""Stage 2: reward-form evolution (paper steps 1-5).

Each iteration the proposer returns N candidates (step 1: initialise, then sample new rewards); each is
trained briefly at every scoring spec (steps 2-3: verify = train + roll out, fanned out over the executor);
the rollouts are scored for violation and objective (step 4: evaluate) and the top-k with their per-spec
scores go back to the proposer. Scoring specs are the boundary set (paper) or, for the "w/o bound"
ablation, random interior specs.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from offline.common.timing import Timer
from offline.common.types import Spec, boundary_set, random_interior
from offline.executors import Executor
from offline.reward.candidates import Candidate, ScoredCandidate, SpecScore, fitness_of
from offline.reward.grammar import GrammarProposer
from offline.reward.llm import LLMProposer, LLMSettings, PromptContext
from offline.stages.train import train_ppo
from plant.scene import load_scene
from plant.spec import FamilySpec


def scoring_specs(family: FamilySpec, cfg: Mapping[str, Any]) -> list[Spec]:
    mode = cfg["reward"]["scoring"]
    b = boundary_set(family)
    if mode == "boundary":
        return b
    if mode == "interior":
        return random_interior(family, len(b), seed=int(cfg["reward"]["seed"]) + 99, exclude=b)
    raise ValueError(f"reward.scoring must be 'boundary' or 'interior', got {mode!r}")


def scene_description(family: FamilySpec) -> str:
    try:
        sc = load_scene(family.scene)
        return getattr(sc, "description", "") or str(getattr(sc, "name", family.scene))
    except Exception:  # pragma: no cover - descriptive only
        return family.title


def make_proposer(family: FamilySpec, cfg: Mapping[str, Any], specs: list[Spec]):
    rc = cfg["reward"]
    if rc["proposer"] == "grammar":
        return GrammarProposer(family, seed=int(rc["seed"]))
    if rc["proposer"] == "llm":
        settings = LLMSettings.resolve(rc.get("llm"))
        if settings is None:
            raise ValueError(
                "reward.proposer=llm needs reward.llm.url/model or DCOPILOT_LLM_URL and DCOPILOT_LLM_MODEL"
            )
        training = {
            "algorithm": "PPO (stable-baselines3)",
            "steps_per_candidate_and_spec": rc["train_steps"],
            "n_envs": cfg["experts"]["n_envs"],
            "control_step": "15 min",
            "episode_days": cfg["env"]["days"],
            "gamma": cfg["experts"]["ppo"]["gamma"],
        }
        ctx = PromptContext(family, scene_description(family), training, [s.as_dict() for s in specs])
        return LLMProposer(family, settings, ctx)
    raise ValueError(f"reward.proposer must be 'grammar' or 'llm', got {rc['proposer']!r}")


def evolve(
    family: FamilySpec, cfg: Mapping[str, Any], executor: Executor, timer: Timer, log=print
) -> dict[str, Any]:
    rc = cfg["reward"]
    specs = scoring_specs(family, cfg)
    proposer = make_proposer(family, cfg, specs)
    tol_t, tol_h = float(cfg["sla"]["temperature_tolerance"]), float(cfg["sla"]["humidity_tolerance"])
    history: list[ScoredCandidate] = []
    top: list[ScoredCandidate] = []
    n_iter, n_cand, k = int(rc["iterations"]), int(rc["candidates"]), int(rc["top_k"])
    for it in range(n_iter):
        with timer.stage("initialize rewards" if it == 0 else "sample new rewards"):
            cands: list[Candidate] = proposer.propose(n_cand, top, it)
        for j, c in enumerate(cands):
            c.uid = f"it{it}-c{j}"
        if not cands:
            log(f"  iteration {it}: the proposer returned no valid candidate")
            continue
        items = [
            {
                "family": family.name,
                "spec": s.as_dict(),
                "reward_source": c.source,
                "steps": int(rc["train_steps"]),
                "n_envs": int(cfg["experts"]["n_envs"]),
                "ppo": dict(cfg["experts"]["ppo"]),
                "seed": int(rc["seed"]) * 100 + it * 10 + j,
                "days": float(cfg["env"]["days"]),
                "eval_days": float(cfg["env"]["eval_days"]),
                "eval_seed": int(cfg["env"]["eval_seed"]),
                "eval_episodes": 2,
                "cfg": dict(cfg),
                "tag": (j, si),
            }
            for j, c in enumerate(cands)
            for si, s in enumerate(specs)
        ]
        with timer.stage("verify rewards"):
            results = executor.map(train_ppo, items, desc=f"reward it {it + 1}/{n_iter}")
        with timer.stage("evaluation"):
            t0 = time.perf_counter()
            scored = []
            for j, c in enumerate(cands):
                rs = [r for r in results if r["tag"][0] == j]
                rs.sort(key=lambda r: r["tag"][1])
                scores = [
                    SpecScore(
                        spec=r["spec"],
                        temperature_violation=r["eval"]["temperature_violation"],
                        humidity_violation=r["eval"]["humidity_violation"],
                        objective=r["eval"]["objective"],
                        hvac_energy=r["eval"]["hvac_energy"],
                        water=r["eval"]["water"],
                        pue=r["eval"]["pue"],
                        wue=r["eval"]["wue"],
                        sla_met=bool(r["eval"]["sla_met"]),
                    )
                    for r in rs
                ]
                fit, met = fitness_of(scores, tol_t, tol_h)
                scored.append(ScoredCandidate(c, scores, fit, met))
            history.extend(scored)
            top = sorted(history, key=lambda s: s.fitness, reverse=True)[:k]
            _ = time.perf_counter() - t0
        best = top[0]
        log(
            f"  iteration {it + 1}/{n_iter}: best fitness {best.fitness:.4f} "
            f"(sla at all specs: {best.sla_met_all}) from {best.candidate.uid}"
        )
    if not top:
        raise RuntimeError("reward evolution produced no scored candidate")
    best = top[0]
    usage = getattr(proposer, "usage", {})
    out = {
        "selected": best.summary(),
        "top_k": [t.summary() for t in top],
        "history": [h.summary() for h in history],
        "scoring": rc["scoring"],
        "scoring_specs": [s.as_dict() for s in specs],
        "proposer": rc["proposer"],
        "usage": usage if isinstance(usage, dict) else {},
        "events": list(getattr(proposer, "events", []))[-50:],
    }
    if not best.sla_met_all:
        log("  WARNING: no candidate met the SLA at every scoring spec; using the best one")
    return out
