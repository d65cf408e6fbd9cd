"""The offline build of one task family: grid -> reward evolution -> experts -> rollouts -> distillation
-> held-out evaluation -> artefact (written atomically through ``policy_artefact.write_artefact``)."""

from __future__ import annotations

import contextlib
import json
import platform
import shlex
import sys
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from offline.common.timing import Timer
from offline.common.types import boundary_set, make_grid, random_interior
from offline.executors import make_executor
from offline.stages import distill as distill_stage
from offline.stages.dagger import run_dagger
from offline.stages.evaluate import (
    aggregate,
    cpn_policy,
    evaluate_policies,
    hyper_thetas,
    main_spec_of,
    versus_expert,
)
from offline.stages.experts import format_quality, quality_table, train_experts, write_csv
from offline.stages.reward_evolution import evolve
from offline.stages.rollouts import collect_pool, save_pool
from plant.spec import FamilySpec, get_family
from policy_artefact.fallback_law import SAFE_SIDE

CONSERVATIVE = SAFE_SIDE  # the manifest's "conservative" actuator values (the contract's defaults)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for mod in ("numpy", "torch", "stable_baselines3", "gymnasium", "numba", "safetensors", "scipy"):
        with contextlib.suppress(Exception):
            out[mod] = __import__(mod).__version__
    return out


def _mu_estimator(family: FamilySpec) -> dict[str, Any] | None:
    try:
        from plant import physics
        from plant.scene import load_scene

        p = load_scene(family.scene).params()
        return {
            "kind": "linear_power",
            "idle_kw_per_unit": float(p[physics.P_IDLE]),
            "peak_kw_per_unit": float(p[physics.P_PEAK]),
        }
    except Exception:  # pragma: no cover - depends on plant internals
        return None


def build_family(
    family_name: str,
    cfg: Mapping[str, Any],
    out_dir: str | Path | None = None,
    work_dir: str | Path | None = None,
    log=print,
    command: str | None = None,
) -> dict[str, Any]:
    fam = get_family(family_name)
    cfg = json.loads(json.dumps(cfg))  # plain copy
    timer = Timer()
    out_dir = Path(out_dir or Path(cfg["output"]["dir"]) / fam.name)
    work = Path(work_dir or Path("runs") / f"build_{fam.name}")
    work.mkdir(parents=True, exist_ok=True)
    (work / "resolved_config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    seed = int(cfg["seed"])
    ex_cfg = cfg["executor"]
    executor = make_executor(ex_cfg["kind"], ex_cfg.get("workers"), ex_cfg.get("address"))
    log(f"[{fam.name}] executor: {executor.describe()}")
    try:
        # 1. grid ----------------------------------------------------------------------------------------
        with timer.stage("specification grid"):
            grid = make_grid(fam, int(cfg["grid"]["n_mu"]), int(cfg["grid"]["n_psi"]))
            bounds = boundary_set(fam)
            val_specs = random_interior(
                fam, int(cfg["distill"]["val_specs"]), int(cfg["distill"]["val_seed"]), grid
            )
            heldout = random_interior(
                fam,
                int(cfg["evaluation"]["heldout_specs"]),
                int(cfg["evaluation"]["heldout_seed"]),
                [*grid, *val_specs],
            )
        log(
            f"[{fam.name}] grid {len(grid)} specs, boundary {len(bounds)}, validation {len(val_specs)}, "
            f"held-out {len(heldout)}"
        )

        # 2. reward evolution ------------------------------------------------------------------------------
        fixed = cfg["reward"].get("fixed_source")
        if fixed:
            evo = {"selected": {"source": fixed, "fitness": None, "scores": []}, "proposer": "fixed"}
            log(f"[{fam.name}] reward form fixed by config")
        else:
            log(
                f"[{fam.name}] reward evolution ({cfg['reward']['proposer']}, scoring={cfg['reward']['scoring']})"
            )
            evo = evolve(fam, cfg, executor, timer, log=log)
        source = evo["selected"]["source"]
        (work / "reward_evolution.json").write_text(json.dumps(evo, indent=1, default=float))
        log(f"[{fam.name}] selected reward form:\n{source}")

        # 3. experts ---------------------------------------------------------------------------------------
        n_retrain = min(int(cfg["evaluation"]["retrain_experts"]), len(heldout))
        oracle_specs = heldout[:n_retrain]
        all_specs = [*grid, *val_specs, *oracle_specs]
        with timer.stage("policy training"):
            experts = train_experts(fam, all_specs, source, cfg, executor, log=log)
        g_exp = experts[: len(grid)]
        v_exp = experts[len(grid) : len(grid) + len(val_specs)]
        o_exp = experts[len(grid) + len(val_specs) :]
        with timer.stage("expert quality (constant-action search)"):
            qrows = quality_table(fam, grid, g_exp, cfg, executor)
        write_csv(qrows, work / "quality_table.csv")
        log(
            f"[{fam.name}] expert quality at the grid specs (vs best constant action):\n{format_quality(qrows)}"
        )
        failed = [r["spec"] for r in qrows if not r["expert_sla_met"]]
        if failed:
            log(f"[{fam.name}] REPORT: {len(failed)} expert(s) miss the SLA after retraining: {failed}")
        use = [i for i, e in enumerate(g_exp) if e["eval"]["sla_met"] or cfg["experts"].get("distil_failed")]
        if not use:
            raise RuntimeError("no expert met its SLA; nothing to distil (see the quality table)")
        mspec = main_spec_of(fam, cfg["distill"]["main_hidden"])
        train_specs = [grid[i] for i in use]
        thetas = np.stack([g_exp[i]["theta"] for i in use])
        v_thetas = np.stack([e["theta"] for e in v_exp])

        # 4. rollouts --------------------------------------------------------------------------------------
        with timer.stage("policy rollout"):
            pool = collect_pool(fam, train_specs, thetas, mspec, cfg, seed=seed * 100 + 10)
            vcfg = json.loads(json.dumps(cfg))
            vcfg["rollouts"]["noise_std"] = [0.0, max(cfg["rollouts"]["noise_std"])]
            vpool = collect_pool(fam, val_specs, v_thetas, mspec, vcfg, seed=seed * 100 + 60)
            save_pool(pool, train_specs, work, "pool")
            save_pool(vpool, val_specs, work, "val_pool")
        log(
            f"[{fam.name}] trajectory pool: {len(pool['obs'])} samples ({len(train_specs)} specs), "
            f"validation {len(vpool['obs'])}"
        )

        # 5. distillation ----------------------------------------------------------------------------------
        base = distill_stage.train_item(fam, pool, vpool, cfg["distill"])
        low, high = base["low"], base["high"]
        seeds = [int(s) for s in cfg["distill"]["seeds"]]
        with timer.stage("hypernetwork training"):
            hyp = executor.map(
                distill_stage.train_model,
                [{**base, "kind": "hyper", "seed": s} for s in seeds],
                "hypernetwork",
            )
        with timer.stage("CPN training"):
            cpn = executor.map(
                distill_stage.train_model, [{**base, "kind": "cpn", "seed": s} for s in seeds], "CPN"
            )
        models = run_dagger(
            fam,
            cfg,
            train_specs,
            thetas,
            mspec,
            [*hyp, *cpn],
            pool,
            base,
            low,
            high,
            executor,
            timer,
            seed=seed * 100 + 30,
            log=log,
        )
        hyp, cpn = models[: len(hyp)], models[len(hyp) :]
        curve_files = distill_stage.write_curves([*hyp, *cpn], work)
        for r in [*hyp, *cpn]:
            log(
                f"[{fam.name}] {r['kind']} seed {r['seed']}: best val NLL {r['best_val_nll']:.3f} at epoch "
                f"{r['best_epoch']} ({r['epochs_run']} run, {r['train_s']:.0f} s)"
            )

        # 6. held-out evaluation ----------------------------------------------------------------------------
        with timer.stage("held-out evaluation"):
            evaluation = _evaluate(fam, cfg, heldout, oracle_specs, o_exp, hyp, cpn, mspec, low, high)
        (work / "evaluation.json").write_text(json.dumps(evaluation, indent=1))
        log(f"[{fam.name}] held-out evaluation:\n{format_evaluation(evaluation)}")

        # 7. artefact ---------------------------------------------------------------------------------------
        with timer.stage("artefact write"):
            manifest = _manifest(
                fam,
                cfg,
                evo,
                grid,
                val_specs,
                heldout,
                hyp[0],
                cpn[0],
                mspec,
                evaluation,
                qrows,
                failed,
                timer,
                executor.describe(),
                command,
            )
            (work / "makespan.txt").write_text(timer.table(f"makespan, family {fam.name}") + "\n")
            extra = {
                "resolved_config.yaml": (work / "resolved_config.yaml").read_bytes(),
                "quality_table.csv": (work / "quality_table.csv").read_bytes(),
                "evaluation.json": (work / "evaluation.json").read_bytes(),
                "reward_evolution.json": (work / "reward_evolution.json").read_bytes(),
                **{f: (work / f).read_bytes() for f in curve_files},
            }
            max_pool = float(cfg["output"].get("max_pool_mb", 5.0)) * 1e6
            if (work / "pool.npz").stat().st_size <= max_pool:  # small pools travel with the artefact
                extra["pool.npz"] = work / "pool.npz"
                extra["pool_specs.json"] = work / "pool_specs.json"
            from policy_artefact import write_artefact

            art = write_artefact(
                out_dir, manifest, {"hypernet": hyp[0]["state"], "cpn": cpn[0]["state"]}, extra_files=extra
            )
        manifest_timings = timer.as_dict()
        (work / "makespan.txt").write_text(timer.table(f"makespan, family {fam.name}") + "\n")
        log(timer.table(f"[{fam.name}] makespan"))
        return {
            "family": fam.name,
            "artefact": str(out_dir),
            "version_hash": art.version_hash,
            "timings": manifest_timings,
            "evaluation": evaluation,
            "quality": qrows,
            "failed_experts": failed,
        }
    finally:
        executor.close()


def _distilled_policies(fam, hyp, cpn, mspec, e_n: np.ndarray) -> dict[str, Any]:
    """`evaluate_policies` entries of every distillation seed's hypernetwork and CPN at the specs `e_n`."""
    n_mu, n_psi = len(fam.mu), len(fam.psi)
    pols: dict[str, Any] = {}
    for r in hyp:
        pols[f"hyper_s{r['seed']}"] = (
            "theta",
            hyper_thetas(r["state"], r["config"], mspec, n_mu, n_psi, e_n),
            mspec,
        )
    for r in cpn:

        def factory(which, r=r):
            return cpn_policy(
                r["state"], r["config"], n_mu, n_psi, len(fam.observations), len(fam.actions), e_n[which]
            )

        pols[f"cpn_s{r['seed']}"] = ("fn", factory)
    return pols


def _evaluate(fam, cfg, heldout, oracle_specs, o_exp, hyp, cpn, mspec, low, high) -> dict[str, Any]:
    e_n = 2.0 * (np.stack([s.vector() for s in heldout]) - low) / (high - low) - 1.0
    pols = {**_distilled_policies(fam, hyp, cpn, mspec, e_n), "random": ("random", None)}
    rows = evaluate_policies(fam, heldout, pols, cfg)
    out: dict[str, Any] = {
        "heldout_specs": [s.as_dict() for s in heldout],
        "per_spec": rows,
        "summary": {k: aggregate(v) for k, v in rows.items()},
    }
    for kind in ("hyper", "cpn"):
        ks = [k for k in rows if k.startswith(kind + "_")]
        out["summary"][f"{kind}_over_seeds"] = {
            "mean_temperature_violation": float(
                np.mean([out["summary"][k]["mean_temperature_violation"] for k in ks])
            ),
            "worst_temperature_violation": float(
                np.max([out["summary"][k]["worst_temperature_violation"] for k in ks])
            ),
            "mean_humidity_violation": float(
                np.mean([out["summary"][k]["mean_humidity_violation"] for k in ks])
            ),
            "worst_humidity_violation": float(
                np.max([out["summary"][k]["worst_humidity_violation"] for k in ks])
            ),
            "mean_temperature_mae": float(np.mean([out["summary"][k]["mean_temperature_mae"] for k in ks])),
            "mean_pue": float(np.mean([out["summary"][k]["mean_pue"] for k in ks])),
            "mean_wue": float(np.mean([out["summary"][k]["mean_wue"] for k in ks])),
            "seeds": len(ks),
        }
    if oracle_specs:
        n = len(oracle_specs)
        ethetas = np.stack([e["theta"] for e in o_exp])
        sub = {"expert": ("theta", ethetas, mspec), **_distilled_policies(fam, hyp, cpn, mspec, e_n[:n])}
        srows = evaluate_policies(fam, oracle_specs, sub, cfg)
        obj = fam.objective if fam.objective in ("energy", "water") else "objective"
        out["vs_retrained_expert"] = {
            "n_specs": n,
            "expert": aggregate(srows["expert"]),
            "expert_per_spec": srows["expert"],
            **{k: versus_expert(v, srows["expert"], obj) for k, v in srows.items() if k != "expert"},
        }
    return out


def format_evaluation(ev: Mapping[str, Any]) -> str:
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


def _manifest(
    fam,
    cfg,
    evo,
    grid,
    val_specs,
    heldout,
    hyp0,
    cpn0,
    mspec,
    evaluation,
    qrows,
    failed,
    timer,
    executor,
    command,
) -> dict[str, Any]:
    def var(v, conservative=False):
        d = {"name": v.name, "unit": v.unit, "low": float(v.low), "high": float(v.high)}
        if v.description:
            d["description"] = v.description
        if conservative:
            c = CONSERVATIVE.get(v.name, 0.5 * (v.low + v.high))
            d["conservative"] = float(min(max(c, v.low), v.high))
        return d

    obs = [var(v) for v in fam.observations]
    sel = evo["selected"]
    version = f"{fam.name}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    m = {
        "family": fam.name,
        "artefact_version": version,
        "title": fam.title,
        "objective": fam.objective,
        "operator_objective": fam.operator_objective,
        "observations": obs,
        "actions": [var(v, True) for v in fam.actions],
        "mu": [var(v) for v in fam.mu],
        "psi": [var(v) for v in fam.psi],
        "sla": {k: float(v) for k, v in fam.sla.items()},
        "trained_envelope": {
            "mu": {v.name: [float(v.low), float(v.high)] for v in fam.mu},
            "psi": {v.name: [float(v.low), float(v.high)] for v in fam.psi},
            "grid": [s.as_dict() for s in grid],
            "validation_specs": [s.as_dict() for s in val_specs],
        },
        "normalisation": {
            "obs_mean": [0.5 * (v.low + v.high) for v in fam.observations],
            "obs_std": [0.5 * (v.high - v.low) for v in fam.observations],
            "spec": "mu/psi map linearly from the envelope [low, high] to [-1, 1]",
            "action": "main-policy mean in [-1, 1] maps linearly to the action bounds",
        },
        "main_policy": mspec.to_manifest(),
        "hypernetwork": hyp0["config"],
        "cpn": {**cpn0["config"], "file": "cpn.safetensors"},
        "reward_form": {
            "source": sel["source"],
            "fitness": sel.get("fitness"),
            "sla_met_all": sel.get("sla_met_all"),
            "scores": sel.get("scores", []),
            "proposer": evo.get("proposer"),
            "scoring": evo.get("scoring"),
            "top_k": [{"source": t["source"], "fitness": t["fitness"]} for t in evo.get("top_k", [])],
            "candidates_scored": len(evo.get("history", [])),
            "llm_usage": evo.get("usage", {}),
        },
        "seeds": {
            "build": int(cfg["seed"]),
            "reward": int(cfg["reward"]["seed"]),
            "distillation": [int(s) for s in cfg["distill"]["seeds"]],
            "shipped_distillation_seed": int(hyp0["seed"]),
            "eval_seed": int(cfg["env"]["eval_seed"]),
        },
        "timings": timer.as_dict(),
        "evaluation": {
            "summary": evaluation["summary"],
            "vs_retrained_expert": {
                k: v for k, v in evaluation.get("vs_retrained_expert", {}).items() if k != "expert_per_spec"
            },
            "n_heldout_specs": len(heldout),
            "experts": {
                "n": len(qrows),
                "sla_failed": failed,
                "mean_violation": float(np.mean([r["expert_temperature_violation"] for r in qrows])),
                "mean_objective_vs_const": float(np.mean([r["objective_vs_const"] for r in qrows])),
            },
            "distillation": {
                "hyper_best_epoch": hyp0["best_epoch"],
                "hyper_best_val_nll": hyp0["best_val_nll"],
                "cpn_best_val_nll": cpn0["best_val_nll"],
            },
            "files": ["evaluation.json", "quality_table.csv", "curves.png"],
        },
        "build": {
            "command": command or " ".join(shlex.quote(a) for a in sys.argv),
            "executor": executor,
            "budgets": {
                "grid": cfg["grid"],
                "reward": {k: cfg["reward"][k] for k in ("iterations", "candidates", "top_k", "train_steps")},
                "experts": {"total_steps": cfg["experts"]["total_steps"], "n_envs": cfg["experts"]["n_envs"]},
                "rollouts": cfg["rollouts"],
                "distill_epochs": cfg["distill"]["epochs"],
            },
            "config_file": "resolved_config.yaml",
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
        },
        "library_versions": _versions(),
    }
    est = _mu_estimator(fam)
    if est:
        m["mu_estimator"] = est
    return m
