"""The offline build of one task family: specs -> reward evolution -> experts -> rollouts -> distillation
-> held-out evaluation -> artefact (written atomically through ``policy_artefact.write_artefact``).

Each stage is a function of the :class:`BuildContext` and the earlier stages' typed results; its files go
to the build's work folder, from which the last stage copies them into the artefact.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import DEFAULT_WORK_DIR, BuildConfig, ConfigError, config_yaml
from offline.common.policy import main_policy_spec
from offline.common.timing import Timer
from offline.common.types import Log, Spec, boundary_set, make_grid, random_interior
from offline.executors import Executor, make_executor
from offline.manifest import SITE_SCENE_FILE, BuildRecord, SiteBuild, build_manifest, format_evaluation
from offline.stages import distill as distill_stage
from offline.stages.dagger import DaggerInputs, run_dagger
from offline.stages.distill import DistillData, Distilled, DistillTask
from offline.stages.evaluate import heldout_evaluation
from offline.stages.experts import QualityTable, format_quality, quality_table, train_experts, write_csv
from offline.stages.reward_evolution import EvolutionResult, evolve
from offline.stages.rollouts import Pool, collect_pool, save_pool
from offline.stages.select import SELECTION_FILE, Selection, select_shipped
from offline.stages.teacher import teacher_pool
from offline.stages.train import PPOResult
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec


@dataclass
class BuildContext:
    """What every stage of one family's build shares: its family, configuration, executor, stage timer,
    work folder and log."""

    fam: FamilySpec
    cfg: BuildConfig
    executor: Executor
    timer: Timer
    work: Path
    log: Log
    site: SiteBuild | None = None

    @property
    def mspec(self) -> MainPolicySpec:
        return main_policy_spec(self.fam, self.cfg.distill.main_hidden)

    @property
    def family_id(self) -> str:
        """The artefact's family id: the family, or a site artefact's ``<family>@<site>``."""
        return self.fam.name if self.site is None else self.site.family_id(self.fam.name)

    def say(self, text: str) -> None:
        self.log(f"[{self.family_id}] {text}")


@dataclass(frozen=True)
class SpecSets:
    """The build's specs: training grid, boundary set, validation and held-out interior specs, and the
    first held-out specs that also get a retrained expert (the oracle)."""

    grid: list[Spec]
    boundary: list[Spec]
    validation: list[Spec]
    heldout: list[Spec]
    oracle: list[Spec]


@dataclass(frozen=True)
class Experts:
    """The experts at the grid, validation and oracle specs, the grid's quality table, and the grid
    experts that are distilled (SLA met, or all with ``experts.distil_failed``)."""

    grid: list[PPOResult]
    validation: list[PPOResult]
    oracle: list[PPOResult]
    quality: QualityTable
    train_specs: list[Spec]
    thetas: np.ndarray  # (len(train_specs), P)


@dataclass(frozen=True)
class Pools:
    train: Pool
    validation: Pool


@dataclass(frozen=True)
class BuildResult:
    """What ``build_family`` returns: where the artefact went and the build's headline results."""

    family: str
    artefact: str
    version_hash: str
    timings: dict[str, float]
    evaluation: dict[str, Any]
    quality: list[dict[str, Any]]
    failed_experts: list[str]


def select_specs(ctx: BuildContext) -> SpecSets:
    cfg, fam = ctx.cfg, ctx.fam
    with ctx.timer.stage("specification grid"):
        grid = make_grid(fam, cfg.grid.n_mu, cfg.grid.n_psi)
        val = random_interior(fam, cfg.distill.val_specs, cfg.distill.val_seed, grid)
        heldout = random_interior(
            fam, cfg.evaluation.heldout_specs, cfg.evaluation.heldout_seed, [*grid, *val]
        )
    specs = SpecSets(
        grid, boundary_set(fam), val, heldout, heldout[: min(cfg.evaluation.retrain_experts, len(heldout))]
    )
    ctx.say(
        f"grid {len(grid)} specs, boundary {len(specs.boundary)}, validation {len(val)}, held-out {len(heldout)}"
    )
    return specs


def select_reward(ctx: BuildContext) -> EvolutionResult:
    rc = ctx.cfg.reward
    if rc.fixed_source:
        evo = EvolutionResult.fixed(rc.fixed_source)
        ctx.say("reward form fixed by config")
    else:
        ctx.say(f"reward evolution ({rc.proposer}, scoring={rc.scoring})")
        evo = evolve(ctx.fam, ctx.cfg, ctx.executor, ctx.timer, log=ctx.log)
    (ctx.work / "reward_evolution.json").write_text(json.dumps(evo.as_dict(), indent=1, default=float))
    ctx.say(f"selected reward form:\n{evo.source}")
    return evo


def train_all_experts(ctx: BuildContext, specs: SpecSets, source: str) -> Experts:
    fam, cfg = ctx.fam, ctx.cfg
    if cfg.teacher.kind == "mpc":  # the MPC teacher labels the pools: no experts (offline.stages.teacher)
        ctx.say("teacher: MPC on each training plant (no PPO experts, no expert quality table)")
        write_csv([], ctx.work / "quality_table.csv")
        return Experts([], [], [], QualityTable([]), list(specs.grid), np.zeros((len(specs.grid), 0)))
    n_grid, n_val = len(specs.grid), len(specs.validation)
    with ctx.timer.stage("policy training"):
        experts = train_experts(
            fam, [*specs.grid, *specs.validation, *specs.oracle], source, cfg, ctx.executor, log=ctx.log
        )
    g_exp = experts[:n_grid]
    with ctx.timer.stage("expert quality (constant-action search)"):
        quality = quality_table(fam, specs.grid, g_exp, cfg, ctx.executor)
    write_csv(quality.rows, ctx.work / "quality_table.csv")
    ctx.say(f"expert quality at the grid specs (vs best constant action):\n{format_quality(quality.rows)}")
    if quality.failed:
        ctx.say(f"REPORT: {len(quality.failed)} expert(s) miss the SLA after retraining: {quality.failed}")
    use = [i for i, e in enumerate(g_exp) if e.eval["sla_met"] or cfg.experts.distil_failed]
    if not use:
        raise RuntimeError("no expert met its SLA; nothing to distil (see the quality table)")
    return Experts(
        grid=g_exp,
        validation=experts[n_grid : n_grid + n_val],
        oracle=experts[n_grid + n_val :],
        quality=quality,
        train_specs=[specs.grid[i] for i in use],
        thetas=np.stack([g_exp[i].theta for i in use]),
    )


def _teacher_pools(ctx: BuildContext, specs: SpecSets) -> tuple[Pool, Pool]:
    cfg, seed, ro, env = ctx.cfg, ctx.cfg.seed, ctx.cfg.rollouts, ctx.cfg.env
    weights = (cfg.objective.energy_weight, cfg.objective.water_weight)

    def pool(specs_: list[Spec], noises: list[float], seed_: int, desc: str) -> Pool:
        return teacher_pool(
            ctx.fam, specs_, env.plants, ro.seeds, noises, float(ro.days),
            env.initial_spread, cfg.teacher, weights, seed_, ctx.executor, desc=desc,
        )  # fmt: skip

    return (
        pool(specs.grid, ro.noise_std, seed * 100 + 10, "teacher rollouts"),
        pool(specs.validation, [0.0, max(ro.noise_std)], seed * 100 + 60, "teacher rollouts (validation)"),
    )


def roll_out(ctx: BuildContext, specs: SpecSets, experts: Experts) -> Pools:
    cfg, seed = ctx.cfg, ctx.cfg.seed
    if cfg.teacher.kind == "mpc":
        with ctx.timer.stage("policy rollout"):
            pool, vpool = _teacher_pools(ctx, specs)
            save_pool(pool, specs.grid, ctx.work, "pool")
            save_pool(vpool, specs.validation, ctx.work, "val_pool")
        ctx.say(f"teacher pool: {len(pool)} samples ({len(specs.grid)} specs), validation {len(vpool)}")
        return Pools(pool, vpool)
    with ctx.timer.stage("policy rollout"):
        pool = collect_pool(
            ctx.fam,
            experts.train_specs,
            experts.thetas,
            ctx.mspec,
            cfg.rollouts,
            seed=seed * 100 + 10,
            plants=cfg.env.plants,
            initial_spread=cfg.env.initial_spread,
        )
        v_thetas = np.stack([e.theta for e in experts.validation])
        vpool = collect_pool(
            ctx.fam,
            specs.validation,
            v_thetas,
            ctx.mspec,
            cfg.rollouts,
            seed=seed * 100 + 60,
            noises=[0.0, max(cfg.rollouts.noise_std)],
            plants=cfg.env.plants,
            initial_spread=cfg.env.initial_spread,
        )
        save_pool(pool, experts.train_specs, ctx.work, "pool")
        save_pool(vpool, specs.validation, ctx.work, "val_pool")
    ctx.say(
        f"trajectory pool: {len(pool)} samples ({len(experts.train_specs)} specs), validation {len(vpool)}"
    )
    return Pools(pool, vpool)


def distill(ctx: BuildContext, experts: Experts, pools: Pools) -> tuple[Distilled, list[str]]:
    """Hypernetworks and CPNs for every distillation seed, then DAgger; returns them and the curve files."""
    data = DistillData.of(ctx.fam, pools.train, pools.validation, ctx.cfg.distill)
    seeds = ctx.cfg.distill.seeds
    with ctx.timer.stage("hypernetwork training"):
        hyp = ctx.executor.map(
            distill_stage.train_model, [DistillTask(data, "hyper", s) for s in seeds], "hypernetwork"
        )
    with ctx.timer.stage("CPN training"):
        cpn = ctx.executor.map(distill_stage.train_model, [DistillTask(data, "cpn", s) for s in seeds], "CPN")
    inputs = DaggerInputs(
        experts.train_specs,
        experts.thetas,
        ctx.mspec,
        data,
        ctx.cfg.rollouts,
        ctx.cfg.seed * 100 + 30,
        plants=ctx.cfg.env.plants,
        initial_spread=ctx.cfg.env.initial_spread,
        teacher=ctx.cfg.teacher if ctx.cfg.teacher.kind == "mpc" else None,
        weights=(ctx.cfg.objective.energy_weight, ctx.cfg.objective.water_weight),
    )
    models = run_dagger(ctx.fam, inputs, [*hyp, *cpn], ctx.executor, ctx.timer, log=ctx.log)
    out = Distilled(hyper=models[: len(hyp)], cpn=models[len(hyp) :])
    curve_files = distill_stage.write_curves(out.models, ctx.work)
    for r in out.models:
        ctx.say(
            f"{r.kind} seed {r.seed}: best val NLL {r.best_val_nll:.3f} at epoch "
            f"{r.best_epoch} ({r.epochs_run} run, {r.train_s:.0f} s)"
        )
    return out, curve_files


def select_seeds(ctx: BuildContext, specs: SpecSets, distilled: Distilled) -> tuple[Distilled, Selection]:
    """The distilled models reordered so the selected seed of each kind comes first (it ships)."""
    with ctx.timer.stage("seed selection"):
        sel = select_shipped(ctx.fam, ctx.cfg, specs.validation, distilled, ctx.mspec)
    (ctx.work / SELECTION_FILE).write_text(json.dumps(sel.as_dict(), indent=1))
    if sel.rule != "first":
        ctx.say(
            f"seed selection on {sel.n_specs} validation specs x {len(sel.plants)} training plants "
            f"(cheapest with mean violation <= {sel.max_violation} C, else the least violating by "
            f"{sel.fallback.replace('_', ' ')}):\n{sel.table()}"
        )
    return sel.apply(distilled), sel


def evaluate_heldout(
    ctx: BuildContext, specs: SpecSets, experts: Experts, distilled: Distilled
) -> dict[str, Any]:
    with ctx.timer.stage("held-out evaluation"):
        evaluation = heldout_evaluation(ctx.fam, ctx.cfg, specs.heldout, experts.oracle, distilled, ctx.mspec)
    (ctx.work / "evaluation.json").write_text(json.dumps(evaluation, indent=1))
    ctx.say(f"held-out evaluation:\n{format_evaluation(evaluation)}")
    return evaluation


def write(ctx: BuildContext, record: BuildRecord, curve_files: list[str], out_dir: Path) -> str:
    """Write the artefact (manifest, weights, the work folder's reports) atomically; returns its hash."""
    from policy_artefact import write_artefact

    work = ctx.work
    with ctx.timer.stage("artefact write"):
        manifest = build_manifest(ctx.fam, ctx.cfg, ctx.mspec, record, ctx.timer, ctx.site)
        (work / "makespan.txt").write_text(ctx.timer.table(f"makespan, family {ctx.family_id}") + "\n")
        names = ["resolved_config.yaml", "quality_table.csv", "evaluation.json", "reward_evolution.json"]
        names += [SELECTION_FILE]
        extra: dict[str, bytes | Path] = {f: (work / f).read_bytes() for f in [*names, *curve_files]}
        if ctx.site is not None:  # the calibrated scene travels with (and is pinned by) the artefact
            extra[SITE_SCENE_FILE] = ctx.site.scene.read_bytes()
        if (work / "pool.npz").stat().st_size <= ctx.cfg.output.max_pool_mb * 1e6:
            extra["pool.npz"] = work / "pool.npz"  # small pools travel with the artefact
            extra["pool_specs.json"] = work / "pool_specs.json"
        hyp0, cpn0 = record.distilled.hyper[0], record.distilled.cpn[0]
        art = write_artefact(
            out_dir, manifest, {"hypernet": hyp0.state, "cpn": cpn0.state}, extra_files=extra
        )
    return art.version_hash


def default_work_dir(family: str) -> Path:
    """Where a build keeps its pools and reports when no work folder is given (``DEFAULT_WORK_DIR``)."""
    return Path(DEFAULT_WORK_DIR.format(family=family))


def build_family(
    family_name: str,
    cfg: BuildConfig,
    out_dir: str | Path | None = None,
    work_dir: str | Path | None = None,
    log: Log = print,
    command: str | None = None,
    site: SiteBuild | None = None,
) -> BuildResult:
    """Build and write the artefact of one family (default: ``<output.dir>/<family>``), keeping the
    intermediate files in ``work_dir`` (default :func:`default_work_dir`). With ``site``, the site
    artefact ``<family>@<site>`` (default folders ``<output.dir>/<family>@<site>``,
    ``runs/build_<family>@<site>``), trained on ``site.scene``: ``cfg.env.plants`` must be exactly it."""
    fam = cfg.env.family(family_name)  # the policy interface (with previous-action inputs if configured)
    family_id = fam.name
    if site is not None:
        family_id = site.family_id(fam.name)
        if list(cfg.env.plants) != [str(site.scene)]:
            raise ConfigError(
                f"env.plants: a site artefact trains on its scene only, expected [{str(site.scene)!r}], "
                f"got {list(cfg.env.plants)}"
            )
    out = Path(out_dir or Path(cfg.output.dir) / family_id)
    work = Path(work_dir or default_work_dir(family_id))
    work.mkdir(parents=True, exist_ok=True)
    (work / "resolved_config.yaml").write_text(config_yaml(cfg))
    ex = cfg.executor
    executor = make_executor(ex.kind, ex.workers, ex.address)
    ctx = BuildContext(fam, cfg, executor, Timer(), work, log, site)
    ctx.say(f"executor: {executor.describe()}")
    try:
        specs = select_specs(ctx)
        evo = select_reward(ctx)
        experts = train_all_experts(ctx, specs, evo.source)
        pools = roll_out(ctx, specs, experts)
        distilled, curve_files = distill(ctx, experts, pools)
        distilled, _ = select_seeds(ctx, specs, distilled)
        evaluation = evaluate_heldout(ctx, specs, experts, distilled)
        record = BuildRecord(
            grid=specs.grid,
            validation=specs.validation,
            heldout=specs.heldout,
            evolution=evo,
            quality=experts.quality,
            distilled=distilled,
            evaluation=evaluation,
            executor=executor.describe(),
            command=command,
        )
        version_hash = write(ctx, record, curve_files, out)
    finally:
        executor.close()
    timings = ctx.timer.as_dict()
    (work / "makespan.txt").write_text(ctx.timer.table(f"makespan, family {family_id}") + "\n")
    log(ctx.timer.table(f"[{family_id}] makespan"))
    return BuildResult(
        family_id, str(out), version_hash, timings, evaluation, experts.quality.rows, experts.quality.failed
    )
