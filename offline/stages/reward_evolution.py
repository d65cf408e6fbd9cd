"""Stage 2: reward-form evolution (paper steps 1-5).

Each iteration the proposer returns N candidates (step 1: initialise, then sample new rewards); each is
trained briefly at every scoring spec (steps 2-3: verify = train + roll out, fanned out over the executor);
the rollouts are scored for violation and objective (step 4: evaluate) and the top-k with their per-spec
scores go back to the proposer. Scoring specs are the boundary set (paper) or, for the "w/o bound"
ablation, random interior specs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from offline.common.config import BuildConfig
from offline.common.timing import Timer
from offline.common.types import Log, Spec, boundary_set, random_interior
from offline.executors import Executor
from offline.reward.candidates import Candidate, CandidateSummary, ScoredCandidate, SpecScore, fitness_of
from offline.reward.grammar import GrammarProposer
from offline.reward.llm import LLMProposer, LLMSettings, PromptContext
from offline.stages.train import PPOResult, PPOTask, train_ppo
from plant.scene import load_scene
from plant.spec import FamilySpec


@dataclass
class EvolutionResult:
    """The selected reward form with the evolution's record (``reward_evolution.json``)."""

    selected: CandidateSummary
    proposer: str
    top_k: list[CandidateSummary] = field(default_factory=list)
    history: list[CandidateSummary] = field(default_factory=list)
    scoring: str | None = None
    scoring_specs: list[dict[str, Any]] = field(default_factory=list)
    usage: dict[str, Any] = field(default_factory=dict)
    events: list[Any] = field(default_factory=list)

    @property
    def source(self) -> str:
        return self.selected["source"]

    @classmethod
    def fixed(cls, source: str) -> EvolutionResult:
        """A reward form set by the configuration (``reward.fixed_source``): no evolution ran."""
        return cls(selected={"source": source, "fitness": None, "scores": []}, proposer="fixed")

    def as_dict(self) -> dict[str, Any]:
        if self.proposer == "fixed":
            return {"selected": self.selected, "proposer": self.proposer}
        return {
            "selected": self.selected,
            "top_k": self.top_k,
            "history": self.history,
            "scoring": self.scoring,
            "scoring_specs": self.scoring_specs,
            "proposer": self.proposer,
            "usage": self.usage,
            "events": self.events,
        }


def scoring_specs(family: FamilySpec, cfg: BuildConfig) -> list[Spec]:
    b = boundary_set(family)
    if cfg.reward.scoring == "boundary":
        return b
    return random_interior(family, len(b), seed=cfg.reward.seed + 99, exclude=b)


def scene_description(family: FamilySpec) -> str:
    try:
        sc = load_scene(family.scene)
        return getattr(sc, "description", "") or str(getattr(sc, "name", family.scene))
    except Exception:  # pragma: no cover - descriptive only
        return family.title


def make_proposer(family: FamilySpec, cfg: BuildConfig, specs: list[Spec]) -> GrammarProposer | LLMProposer:
    rc = cfg.reward
    if rc.proposer == "grammar":
        return GrammarProposer(family, seed=rc.seed)
    settings = LLMSettings.resolve(rc.llm)
    if settings is None:
        raise ValueError(
            "reward.proposer=llm needs reward.llm.url/model or DCOPILOT_LLM_URL and DCOPILOT_LLM_MODEL"
        )
    training = {
        "algorithm": "PPO (stable-baselines3)",
        "steps_per_candidate_and_spec": rc.train_steps,
        "n_envs": cfg.experts.n_envs,
        "control_step": "15 min",
        "episode_days": cfg.env.days,
        "gamma": cfg.experts.ppo.gamma,
    }
    ctx = PromptContext(family, scene_description(family), training, [s.as_dict() for s in specs])
    return LLMProposer(family, settings, ctx)


def _score(r: PPOResult) -> SpecScore:
    ev = r.eval
    return SpecScore(
        spec=r.spec.as_dict(),
        temperature_violation=ev["temperature_violation"],
        humidity_violation=ev["humidity_violation"],
        objective=ev["objective"],
        hvac_energy=ev["hvac_energy"],
        water=ev["water"],
        pue=ev["pue"],
        wue=ev["wue"],
        sla_met=bool(ev["sla_met"]),
    )


def evolve(
    family: FamilySpec, cfg: BuildConfig, executor: Executor, timer: Timer, log: Log = print
) -> EvolutionResult:
    rc = cfg.reward
    specs = scoring_specs(family, cfg)
    proposer = make_proposer(family, cfg, specs)
    tol_t, tol_h = cfg.sla.temperature_tolerance, cfg.sla.humidity_tolerance
    history: list[ScoredCandidate] = []
    top: list[ScoredCandidate] = []
    n_iter, n_cand, k = rc.iterations, rc.candidates, rc.top_k
    for it in range(n_iter):
        with timer.stage("initialize rewards" if it == 0 else "sample new rewards"):
            cands: list[Candidate] = proposer.propose(n_cand, top, it)
        for j, c in enumerate(cands):
            c.uid = f"it{it}-c{j}"
        if not cands:
            log(f"  iteration {it}: the proposer returned no valid candidate")
            continue
        tasks = [
            PPOTask.of(cfg, family.name, s, c.source, rc.train_steps, rc.seed * 100 + it * 10 + j, (j, si))
            for j, c in enumerate(cands)
            for si, s in enumerate(specs)
        ]
        with timer.stage("verify rewards"):
            results: list[PPOResult] = executor.map(train_ppo, tasks, desc=f"reward it {it + 1}/{n_iter}")
        with timer.stage("evaluation"):
            scored = []
            for j, c in enumerate(cands):
                rs = sorted((r for r in results if r.tag[0] == j), key=lambda r: r.tag[1])
                scores = [_score(r) for r in rs]
                fit, met = fitness_of(scores, tol_t, tol_h)
                scored.append(ScoredCandidate(c, scores, fit, met))
            history.extend(scored)
            top = sorted(history, key=lambda s: s.fitness, reverse=True)[:k]
        best = top[0]
        log(
            f"  iteration {it + 1}/{n_iter}: best fitness {best.fitness:.4f} "
            f"(sla at all specs: {best.sla_met_all}) from {best.candidate.uid}"
        )
    if not top:
        raise RuntimeError("reward evolution produced no scored candidate")
    best = top[0]
    usage = getattr(proposer, "usage", {})
    if not best.sla_met_all:
        log("  WARNING: no candidate met the SLA at every scoring spec; using the best one")
    return EvolutionResult(
        selected=best.summary(),
        top_k=[t.summary() for t in top],
        history=[h.summary() for h in history],
        scoring=rc.scoring,
        scoring_specs=[s.as_dict() for s in specs],
        proposer=rc.proposer,
        usage=usage if isinstance(usage, dict) else {},
        events=list(getattr(proposer, "events", []))[-50:],
    )
