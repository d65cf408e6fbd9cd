"""Which distillation seed ships: closed-loop selection on the validation specs over every training plant.

The build trains each model kind (hypernetwork, CPN) from several seeds, and their held-out objectives differ
by more than the gaps this project chases: family b's three hypernetworks with the 0.02 C MPC teacher rode
0.67 / 0.82 / 0.76 C above the setpoint (MAE) at PUE 1.2356 / 1.2333 / 1.2341 on the build's held-out
check; the artefact used to ship the first seed whatever it did. With ``distill.select: validation`` every
seed runs the build's validation specs (off the training grid; never the held-out specs) on every training
plant (``env.plants``), all on identical episodes, and the cheapest seed (mean objective) among those that
hold the SLA there ships: mean temperature violation <= ``distill.select_max_violation`` (0.005 C), humidity
<= 5x that in %RH. If none holds it, the least violating one ships: by default (``distill.select_fallback:
worst_plant``) the one whose worst training plant is least violated, since an operator's plant may be any
of them (``mean`` ranks by the mean over all plants, the rule of the resolved configs that predate the key).
``first`` keeps the old rule. The
episodes start as the training ones do (``env.initial_spread``, up to 5 C above the setpoint in the
committed builds), so a seed is judged on how it recovers as well as on how it holds the band (the two are
not measured apart); in d and e no seed reached 0.005 C.

Why 0.005 C: at 0.02 C family b shipped its warmest seed (validation 0.0085 C), which on the 20 held-out
specs was 1.2 % cheaper than the tuned PI but as often out of band (0.012 C mean, 17 % of the summer steps
on the nominal plant, the PI's own level). At 0.005 C it ships seed 0 (validation 0.0017 C): 0.2 % cheaper
than the PI at 0.0003 C (docs/offline.md). The bound was set after that held-out measurement.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from offline.common.config import BuildConfig
from offline.common.types import Spec
from offline.stages.distill import Distilled, DistilledModel, spec_bounds
from offline.stages.evaluate import PolicyFactory, distilled_policies
from offline.stages.simulate import run_episodes
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import normalise_spec

SELECTION_FILE = "seed_selection.json"  # in the work folder and the artefact
HUMIDITY_PER_C = 5.0  # %RH of humidity violation allowed per C of temperature violation (as the MPC margin)


@dataclass(frozen=True)
class SeedScore:
    """One distilled model's validation episodes, averaged (C, %RH, the family's objective)."""

    name: str  # hyper_s<seed> / cpn_s<seed>
    seed: int
    mean_temperature_violation: float
    worst_temperature_violation: float  # the worst single step over every episode
    mean_humidity_violation: float
    mean_objective: float
    eligible: bool
    # mean violation per training plant (C, humidity counted as %RH / HUMIDITY_PER_C)
    plant_violation: dict[str, float] = field(default_factory=dict)

    @property
    def violation(self) -> float:
        """Mean violation over every episode, humidity counted as %RH / HUMIDITY_PER_C."""
        return self.mean_temperature_violation + self.mean_humidity_violation / HUMIDITY_PER_C

    @property
    def worst_plant_violation(self) -> float:
        """The largest per-plant mean violation (the mean when no per-plant scores were kept)."""
        return max(self.plant_violation.values(), default=self.violation)


@dataclass(frozen=True)
class Selection:
    """The scores of every seed, the rule, and the index (into ``Distilled.hyper`` / ``.cpn``) that ships."""

    rule: str
    max_violation: float
    fallback: str  # how the least violating seed is ranked when none is eligible: "mean" / "worst_plant"
    plants: list[str]
    n_specs: int
    hyper: list[SeedScore]
    cpn: list[SeedScore]
    hyper_index: int
    cpn_index: int

    def as_dict(self) -> dict[str, Any]:
        return {
            **{k: v for k, v in asdict(self).items() if k not in ("hyper", "cpn")},
            "hyper": [{**asdict(s), "worst_plant_violation": s.worst_plant_violation} for s in self.hyper],
            "cpn": [{**asdict(s), "worst_plant_violation": s.worst_plant_violation} for s in self.cpn],
            "shipped_hyper_seed": self.hyper[self.hyper_index].seed if self.hyper else None,
            "shipped_cpn_seed": self.cpn[self.cpn_index].seed if self.cpn else None,
        }

    def apply(self, distilled: Distilled) -> Distilled:
        """``distilled`` with the selected models first (the artefact ships the first of each kind)."""

        def first(models: list[DistilledModel], i: int) -> list[DistilledModel]:
            return [models[i], *models[:i], *models[i + 1 :]]

        return Distilled(
            hyper=first(distilled.hyper, self.hyper_index), cpn=first(distilled.cpn, self.cpn_index)
        )

    def table(self) -> str:
        rows = [
            f"{'model':<10} {'mean viol':>9} {'worst':>6} {'hum viol':>8} {'worst plant':>22} {'objective':>9}  ships"
        ]
        for scores, idx in ((self.hyper, self.hyper_index), (self.cpn, self.cpn_index)):
            for i, s in enumerate(scores):
                mark = "<-" if i == idx else ("" if s.eligible else "(misses SLA)")
                wp = max(s.plant_violation, key=s.plant_violation.__getitem__, default="-")
                rows.append(
                    f"{s.name:<10} {s.mean_temperature_violation:9.4f} {s.worst_temperature_violation:6.3f} "
                    f"{s.mean_humidity_violation:8.4f} {wp[:15]:>15} {s.worst_plant_violation:6.4f} "
                    f"{s.mean_objective:9.5f}  {mark}"
                )
        return "\n".join(rows)


def pick(scores: Sequence[SeedScore], fallback: str = "mean") -> int:
    """The cheapest eligible score's index; with none eligible, the least violating (ties: the first):
    by the mean over every plant (``fallback="mean"``) or by its worst plant (``"worst_plant"``)."""
    ok = [i for i, s in enumerate(scores) if s.eligible]
    if ok:
        return min(ok, key=lambda i: (scores[i].mean_objective, i))
    if fallback not in ("mean", "worst_plant"):
        raise ValueError(f"distill.select_fallback: expected 'mean' or 'worst_plant', got {fallback!r}")

    def badness(i: int) -> tuple[float, int]:
        s = scores[i]
        return (s.worst_plant_violation if fallback == "worst_plant" else s.violation, i)

    return min(range(len(scores)), key=badness)


def score_models(
    fam: FamilySpec,
    cfg: BuildConfig,
    specs: Sequence[Spec],
    policies: dict[str, PolicyFactory],
    seeds: dict[str, int],
) -> list[SeedScore]:
    """Every policy on ``specs`` x ``cfg.env.plants`` (one episode each, ``env.eval_days`` long, the same
    workload/weather seeds for every policy)."""
    plants = list(cfg.env.plants)
    ew, ww = cfg.objective.energy_weight, cfg.objective.water_weight
    bound = cfg.distill.select_max_violation
    seed = cfg.env.eval_seed + 900
    env_specs = [s for s in specs for _ in plants]  # env i runs plants[i % len(plants)] (run_episodes)
    env_which = np.repeat(np.arange(len(specs)), len(plants))
    env_seeds = [seed + i for i in range(len(env_specs))]
    out = []
    for name, factory in policies.items():
        res, _ = run_episodes(
            fam, env_specs, factory(env_which), seed, float(cfg.env.eval_days), env_seeds=env_seeds,
            plants=plants, initial_spread=cfg.env.initial_spread,
        )  # fmt: skip
        rows = [res.row(i, ew, ww) for i in range(len(env_specs))]
        tv = float(np.mean([r["temperature_violation"] for r in rows]))
        hv = float(np.mean([r["humidity_violation"] for r in rows]))
        per_plant = {
            p: float(
                np.mean(
                    [
                        r["temperature_violation"] + r["humidity_violation"] / HUMIDITY_PER_C
                        for i, r in enumerate(rows)
                        if i % len(plants) == k
                    ]
                )
            )
            for k, p in enumerate(plants)
        }
        out.append(
            SeedScore(
                name=name,
                seed=seeds[name],
                mean_temperature_violation=tv,
                worst_temperature_violation=float(max(r["max_temperature_violation"] for r in rows)),
                mean_humidity_violation=hv,
                mean_objective=float(np.mean([r["objective"] for r in rows])),
                eligible=tv <= bound and hv <= HUMIDITY_PER_C * bound,
                plant_violation=per_plant,
            )
        )
    return out


def select_shipped(
    fam: FamilySpec,
    cfg: BuildConfig,
    validation: Sequence[Spec],
    distilled: Distilled,
    mspec: MainPolicySpec,
) -> Selection:
    """Score every distilled model on the validation specs and pick the ones to ship (``distill.select``)."""
    rule = cfg.distill.select
    bound = cfg.distill.select_max_violation
    fallback = cfg.distill.select_fallback
    plants = list(cfg.env.plants)
    if rule == "first" or not validation:
        return Selection("first", bound, fallback, plants, len(validation), [], [], 0, 0)
    low, high = spec_bounds(fam)
    e_n = normalise_spec(np.stack([s.vector() for s in validation]), low, high)
    pols = distilled_policies(fam, distilled.hyper, distilled.cpn, mspec, e_n)
    seeds = {f"{r.kind}_s{r.seed}": r.seed for r in distilled.models}
    hyper = score_models(
        fam, cfg, validation, {k: v for k, v in pols.items() if k.startswith("hyper_")}, seeds
    )
    cpn = score_models(fam, cfg, validation, {k: v for k, v in pols.items() if k.startswith("cpn_")}, seeds)
    return Selection(
        rule, bound, fallback, plants, len(validation), hyper, cpn, pick(hyper, fallback), pick(cpn, fallback)
    )
