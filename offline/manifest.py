"""The artefact manifest of an offline build (``manifest.json``, format: ``policy_artefact/FORMAT.md``)
and the build's evaluation summary table."""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import BuildConfig
from offline.common.timing import Timer
from offline.common.types import Spec
from offline.stages.distill import Distilled
from offline.stages.experts import QualityTable
from offline.stages.reward_evolution import EvolutionResult
from plant.spec import CONTEXT_PREFIX, PREVIOUS_PREFIX, FamilySpec, Var
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.fallback_law import SAFE_SIDE
from policy_artefact.manifest import (
    Action,
    Build,
    CpnSection,
    Evaluation,
    Executor,
    HypernetworkSection,
    MainPolicySection,
    ManifestDraft,
    MuEstimator,
    MuExtrapolation,
    Normalisation,
    Observation,
    RewardForm,
    Seeds,
    SiteBlock,
    Sla,
    SpecPoint,
    TrainedEnvelope,
)
from policy_artefact.manifest import Var as ManifestVar
from policy_artefact.writer import library_versions

CONSERVATIVE = SAFE_SIDE  # the manifest's "conservative" actuator values (the contract's safe side)
SITE_SCENE_FILE = "scene.yaml"  # a site artefact's copy of its calibrated scene


@dataclass(frozen=True)
class SiteBuild:
    """A site artefact's build (``--scene``/``--site``): the site id and the calibrated scene it trains on
    (``env.plants == [str(scene)]``). The artefact's family id is ``<base>@<site>``."""

    site: str
    scene: Path

    def family_id(self, base: str) -> str:
        from policy_artefact import site_family_id

        return site_family_id(base, self.site)


@dataclass(frozen=True)
class BuildRecord:
    """What a finished build records in its manifest beyond the family and configuration."""

    grid: list[Spec]
    validation: list[Spec]
    heldout: list[Spec]
    evolution: EvolutionResult
    quality: QualityTable
    distilled: Distilled
    evaluation: dict[str, Any]
    executor: dict[str, Any]
    command: str | None


def _mu_estimator(family: FamilySpec, scene: str | Path | None = None) -> MuEstimator | None:
    """The telemetry estimator's per-server power line, from ``scene`` (default: the family's own)."""
    try:
        from plant import kernel_layout as kl
        from plant.scene import load_scene

        p = load_scene(scene if scene is not None else family.scene).params()
        idle, peak = float(p[kl.P_IDLE]), float(p[kl.P_PEAK])
        marks: list[MuExtrapolation] = []
        if scene is not None:  # a site: its identified IT model and what the trend log did not reach
            from plant.identify.report_file import read_provenance

            # the calibrated scene's IT terms are the identified model on the logged range (idle floor
            # a / (a + b) of the fit), so idle and peak above are the identified ones; add the marks
            prov = read_provenance(scene)
            if prov is not None:
                marks = [MuExtrapolation(parameter=e.parameter, quantity=e.quantity, low=e.low, high=e.high)
                         for e in prov.extrapolated]  # fmt: skip
        extra: dict[str, Any] = {"extrapolated": marks} if marks else {}
        return MuEstimator(kind="linear_power", idle_kw_per_unit=idle, peak_kw_per_unit=peak, **extra)
    except Exception:  # pragma: no cover - depends on plant internals
        return None


def _obs_var(v: Var, fam: FamilySpec, scene: str | Path | None = None) -> Observation:
    """An observation entry; a previous action says which action it is (policy_artefact.previous_action),
    a plant-context input which plant parameter and its nominal rule (policy_artefact.plant_context)."""
    d = _var_fields(v)
    if v.name in fam.previous_action_names:
        d["previous_action"] = v.name.removeprefix(PREVIOUS_PREFIX)
    if v.name in fam.plant_context_names:
        from plant.identify.parameters import mu_of_scene
        from plant.scene import load_scene
        from policy_artefact.plant_context import AIRFLOW, NOMINAL_KEYS

        par = v.name.removeprefix(CONTEXT_PREFIX)
        d["plant_parameter"] = par
        # the artefact's own plant (the family's scene, or a site's calibrated one): what the service
        # assumes until the zone's online estimate is identified
        sc = load_scene(scene if scene is not None else fam.scene)
        if par == AIRFLOW:
            d[NOMINAL_KEYS[par]] = float(sc.acu["design_airflow"])
        else:  # a parameter that does not scale with the servers: the scene's own value
            d[NOMINAL_KEYS[par]] = float(mu_of_scene(sc, 1.0).as_dict()[par])
    return Observation(**d)


def _var_fields(v: Var) -> dict[str, Any]:
    """A variable's manifest fields (a description only where it has one)."""
    d: dict[str, Any] = {"name": v.name, "unit": v.unit, "low": float(v.low), "high": float(v.high)}
    if v.description:
        d["description"] = v.description
    return d


def _action(v: Var) -> Action:
    c = CONSERVATIVE.get(v.name, 0.5 * (v.low + v.high))
    return Action(**_var_fields(v), conservative=float(min(max(c, v.low), v.high)))


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def build_manifest(
    fam: FamilySpec,
    cfg: BuildConfig,
    mspec: MainPolicySpec,
    rec: BuildRecord,
    timer: Timer,
    site: SiteBuild | None = None,
) -> ManifestDraft:
    """The manifest of a build; with ``site`` that of the site artefact ``<family>@<site>``, whose ``site``
    block names the scene file the writer copies in (:data:`SITE_SCENE_FILE`; the writer fills in its
    ``scene_sha256`` from the copied file's hash)."""
    sel, evo = rec.evolution.selected, rec.evolution
    hyp0, cpn0 = rec.distilled.hyper[0], rec.distilled.cpn[0]
    qrows, evaluation = rec.quality.rows, rec.evaluation
    family_id = fam.name if site is None else site.family_id(fam.name)
    version = f"{family_id}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    scene = site.scene if site is not None else None
    optional: dict[str, Any] = {}
    if site is not None:
        optional["site"] = SiteBlock(base_family=fam.name, site=site.site, scene_file=SITE_SCENE_FILE)
    est = _mu_estimator(fam, scene)
    if est:
        optional["mu_estimator"] = est
    return ManifestDraft(
        family=family_id,
        artefact_version=version,
        title=fam.title if site is None else f"{fam.title} (site {site.site})",
        objective=fam.objective,
        operator_objective=fam.operator_objective,
        observations=[_obs_var(v, fam, scene) for v in fam.observations],
        actions=[_action(v) for v in fam.actions],
        mu=[ManifestVar(**_var_fields(v)) for v in fam.mu],
        psi=[ManifestVar(**_var_fields(v)) for v in fam.psi],
        sla=Sla(**{k: float(v) for k, v in fam.sla.items()}),
        trained_envelope=TrainedEnvelope(
            mu={v.name: [float(v.low), float(v.high)] for v in fam.mu},
            psi={v.name: [float(v.low), float(v.high)] for v in fam.psi},
            grid=[SpecPoint(**s.as_dict()) for s in rec.grid],
            validation_specs=[SpecPoint(**s.as_dict()) for s in rec.validation],
        ),
        normalisation=Normalisation(
            obs_mean=[0.5 * (v.low + v.high) for v in fam.observations],
            obs_std=[0.5 * (v.high - v.low) for v in fam.observations],
            spec="mu/psi map linearly from the envelope [low, high] to [-1, 1]",
            action="main-policy mean in [-1, 1] maps linearly to the action bounds",
        ),
        main_policy=MainPolicySection(**mspec.to_manifest()),
        hypernetwork=HypernetworkSection(**hyp0.config),
        cpn=CpnSection(**cpn0.config, file="cpn.safetensors"),
        reward_form=RewardForm(
            source=sel["source"],
            fitness=sel.get("fitness"),
            sla_met_all=sel.get("sla_met_all"),
            scores=sel.get("scores", []),
            proposer=evo.proposer,
            scoring=evo.scoring,
            top_k=[{"source": t["source"], "fitness": t["fitness"]} for t in evo.top_k],
            candidates_scored=len(evo.history),
            llm_usage=evo.usage,
        ),
        seeds=Seeds(
            build=cfg.seed,
            reward=cfg.reward.seed,
            distillation=list(cfg.distill.seeds),
            shipped_distillation_seed=hyp0.seed,
            shipped_cpn_seed=cpn0.seed,
            selection=cfg.distill.select,  # seed_selection.json holds every seed's validation scores
            selection_fallback=cfg.distill.select_fallback,
            eval_seed=cfg.env.eval_seed,
        ),
        timings=timer.as_dict(),
        evaluation=Evaluation(
            summary=evaluation["summary"],
            vs_retrained_expert={
                k: v for k, v in evaluation.get("vs_retrained_expert", {}).items() if k != "expert_per_spec"
            },
            n_heldout_specs=len(rec.heldout),
            experts={
                "n": len(qrows),
                "sla_failed": rec.quality.failed,
                "mean_violation": _mean([r["expert_temperature_violation"] for r in qrows]),
                "mean_objective_vs_const": _mean([r["objective_vs_const"] for r in qrows]),
            },
            distillation={
                "hyper_best_epoch": hyp0.best_epoch,
                "hyper_best_val_nll": hyp0.best_val_nll,
                "cpn_best_val_nll": cpn0.best_val_nll,
            },
            files=["evaluation.json", "quality_table.csv", "curves.png"],
        ),
        teacher=cfg.teacher.model_dump(mode="python"),
        build=Build(
            command=rec.command or " ".join(shlex.quote(a) for a in sys.argv),
            executor=Executor(**rec.executor),
            budgets={
                "grid": cfg.grid.model_dump(),
                "reward": cfg.reward.model_dump(include={"iterations", "candidates", "top_k", "train_steps"}),
                "experts": cfg.experts.model_dump(include={"total_steps", "n_envs"}),
                "rollouts": cfg.rollouts.model_dump(),
                "distill_epochs": cfg.distill.epochs,
            },
            config_file="resolved_config.yaml",
            finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"),
            **({"plants": list(cfg.env.plants)} if site is not None else {}),
        ),
        library_versions=library_versions(
            "numpy", "torch", "stable_baselines3", "gymnasium", "numba", "safetensors", "scipy"
        ),
        **optional,
    )


def format_evaluation(ev: Mapping[str, Any]) -> str:
    """The held-out summary as a text table (the build's log)."""
    s = ev["summary"]
    lines = [
        f"{'policy':14s} {'mean viol':>9s} {'worst viol':>10s} {'hum viol':>8s} {'MAE':>6s} {'PUE':>7s} {'WUE':>7s}"
    ]
    for k, v in s.items():
        if k.endswith("_over_seeds"):
            continue
        lines.append(
            f"{k:14s} {v['mean_temperature_violation']:9.3f} {v['worst_temperature_violation']:10.3f} "
            f"{v['mean_humidity_violation']:8.3f} {v['mean_temperature_mae']:6.3f} {v['mean_pue']:7.4f} "
            f"{v['mean_wue']:7.4f}"
        )
    if "vs_retrained_expert" in ev:
        vr = ev["vs_retrained_expert"]
        lines.append(
            f"vs retrained experts at {vr['n_specs']} held-out specs (expert mean viol "
            f"{vr['expert']['mean_temperature_violation']:.3f} C):"
        )
        for k, v in vr.items():
            if isinstance(v, dict) and "mean_violation_gap" in v:
                lines.append(
                    f"  {k:12s} viol gap mean {v['mean_violation_gap']:+.3f} worst {v['worst_violation_gap']:+.3f} C; "
                    f"{v['objective_metric']} gap mean {100 * v['mean_objective_gap_rel']:+.2f}% "
                    f"worst {100 * v['worst_objective_gap_rel']:+.2f}%"
                )
    return "\n".join(lines)
