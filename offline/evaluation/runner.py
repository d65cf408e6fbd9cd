"""Evaluate the requested methods of one family on the held-out protocol and write raw results.

Expensive steps (PID tuning, PPO experts, reduced builds, MPC episodes) are cached under
``<cache>/<budget>/<family>`` so a family can be re-run, extended with more methods, or its tables rebuilt
without recomputation.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import BuildConfig, load_config, read_config
from offline.common.types import Log, Spec, make_grid, random_interior
from offline.evaluation import (
    ablation,
    cpn,
    dcopilot,
    fixed_drl,
    mpc,
    oracle,
    pid,
    piecewise,
    scenarios,
)
from offline.evaluation.base import Context, Method, cached
from offline.evaluation.budgets import Budget
from offline.evaluation.progress import Progress
from offline.evaluation.protocol import episodes, heldout_specs, simulate
from plant.spec import FamilySpec, get_family


def _maml(ctx: Context) -> Method:
    from offline.evaluation import maml  # imports torch: only when run

    return maml.prepare(ctx)


def _pearl(ctx: Context) -> Method:
    from offline.evaluation import pearl  # imports torch: only when run

    return pearl.prepare(ctx)


PREPARE: dict[str, Callable[[Context], Method]] = {
    "pid": pid.prepare,
    "fixed_drl": fixed_drl.prepare,
    "cpn": cpn.prepare,
    "abl": ablation.prepare_abl,
    "piecewise": piecewise.prepare,
    "dcopilot_small": ablation.prepare_small,
    "dcopilot": dcopilot.prepare,
    "maml": _maml,
    "pearl": _pearl,
    "oracle": oracle.prepare,
    "mpc": mpc.prepare,
}
ALL_METHODS = tuple(PREPARE)


def make_context(
    family: str, budget: Budget, models: Path, cache: Path, build_work: Path, log: Log = print
) -> Context:
    """Context of one family. Before its artefact exists, the build's work folder ``build_work`` (the
    build's ``--work-dir``) supplies the resolved configuration and the selected reward form, so the
    baselines can run early."""
    fam = get_family(family)
    art = None
    adir = models / fam.name
    work = build_work
    if (adir / "manifest.json").exists():
        from policy_artefact import load_artefact

        art = load_artefact(adir)
    cfg_file = next(
        (p for p in (adir / "resolved_config.yaml", work / "resolved_config.yaml") if p.exists()), None
    )
    if art is not None and not (adir / "resolved_config.yaml").exists():
        cfg_file = None
    cfg = read_config(cfg_file) if cfg_file else load_config(fam.name, None, [], budget="fast")
    fam = cfg.env.family(fam.name)  # the artefact's policy interface (previous-action inputs if built so)
    source = ""
    if art is not None:
        source = art.manifest.reward_form.source or ""
    pending = (
        art is None
        and (work / "resolved_config.yaml").exists()
        and not (work / "reward_evolution.json").exists()
    )
    if not source and not pending:  # pending: the build has not selected its form yet (DRL baselines wait)
        source = _default_source(fam, cfg, work)
    if art is not None:
        env = art.manifest.trained_envelope
        extra = [Spec.make(d.mu, d.psi) for d in (*env.grid, *env.validation_specs)] if env else []
    else:  # the build's grid and validation specs are deterministic functions of its configuration
        grid = make_grid(fam, cfg.grid.n_mu, cfg.grid.n_psi)
        extra = [*grid, *random_interior(fam, cfg.distill.val_specs, cfg.distill.val_seed, grid)]
    specs = heldout_specs(fam, budget.n_fixed_specs, budget.n_random_specs, extra)
    ctx = Context(
        fam=fam,
        budget=budget,
        cfg=cfg,
        specs=specs,
        cache=cache / budget.name / fam.name,
        artefact=art,
        reward_source=source,
        log=log,
    )
    ctx.cache.mkdir(parents=True, exist_ok=True)
    return ctx


def _default_source(fam: FamilySpec, cfg: BuildConfig, work: Path) -> str:
    """Without an artefact: the build's reward form from its work folder, else the grammar's first form."""
    p = work / "reward_evolution.json"
    if p.exists():
        return str(json.loads(p.read_text())["selected"]["source"])
    from offline.reward.grammar import GrammarProposer

    return GrammarProposer(fam, seed=cfg.reward.seed).propose(1, [], 0)[0].source


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def evaluate_method(ctx: Context, m: Method) -> list[dict[str, Any]]:
    b = ctx.budget
    specs = m.specs if m.specs is not None else ctx.specs
    es, ed = episodes(specs, b.seeds)
    key = {
        "info": _jsonable({k: v for k, v in m.info.items() if k != "curves"}),
        "specs": [s.key() for s in specs],
        "seeds": list(b.seeds),
        "days": b.days,
        "v": 1,
    }

    def run() -> list[dict[str, Any]]:
        return simulate(ctx.fam, es, ed, b.days, m.make(es)).rows(ctx.ew, ctx.ww)

    return cached(ctx, f"episodes_{m.key}", key, run)


def run_family(
    family: str,
    budget: Budget,
    methods: Sequence[str],
    out: Path,
    models: Path,
    cache: Path,
    build_work: Path,
    figures: bool = True,
    log: Log = print,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Evaluate ``methods`` for one family and write ``<out>/raw/<family>/`` (one JSON per method);
    ``progress`` is told as each method (and the figure data) ends."""
    ctx = make_context(family, budget, models, cache, build_work, log)
    fam = ctx.fam.name
    raw = out / "raw" / fam
    raw.mkdir(parents=True, exist_ok=True)
    status: dict[str, Any] = {}
    log(
        f"[{fam}] {len(ctx.specs)} held-out specs x {len(budget.seeds)} seeds x {budget.days:g} days; artefact: {ctx.artefact.path if ctx.artefact else 'none'}"
    )
    for key in methods:
        if key == "piecewise" and fam not in budget.piecewise_families:
            status[key] = (
                f"not run for family {fam} at budget {budget.name} (piecewise_families={list(budget.piecewise_families)})"
            )
            _tell(progress, fam, key, "not run")
            continue
        if key == "dcopilot_small" and fam not in budget.small_build_families:
            status[key] = (
                f"not run for family {fam} at budget {budget.name} (small_build_families={list(budget.small_build_families)})"
            )
            _tell(progress, fam, key, "not run")
            continue
        t0 = time.perf_counter()
        try:
            m = PREPARE[key](ctx)
            ctx.methods[key] = m
            rows = evaluate_method(ctx, m)
        except Exception as exc:  # one failing method must not sink the others; it is reported
            status[key] = f"failed: {exc!r}"
            log(f"[{fam}] {key} FAILED: {exc!r}\n{traceback.format_exc()}")
            _tell(progress, fam, key, "FAILED")
            continue
        dt = time.perf_counter() - t0
        rec = {
            "key": key,
            "label": m.label,
            "family": fam,
            "budget": budget.name,
            "deployable": m.deployable,
            "zero_shot": m.zero_shot,
            "info": _jsonable(m.info),
            "rows": rows,
            "wall_s": dt,
        }
        (raw / f"{key}.json").write_text(json.dumps(rec, indent=1))
        tv = np.mean([r["temperature_violation"] for r in rows])
        log(
            f"[{fam}] {key:15s} viol {tv:.3f} C  obj {np.mean([r['objective'] for r in rows]):.4f}  ({dt:.0f} s)"
        )
        status[key] = "ok"
        _tell(progress, fam, key, f"{dt:.0f} s")
    if figures:
        status.update(_figure_data(ctx, raw))
        _tell(progress, fam, "figures")
    sfile = raw / "status.json"
    if sfile.exists():  # runs of other methods of this family keep their entries
        old = json.loads(sfile.read_text())
        if old.get("budget", {}).get("name") == budget.name:
            status = {**old.get("status", {}), **status}
    sfile.write_text(
        json.dumps(
            {
                "family": fam,
                "budget": budget.as_dict(),
                "specs": [s.as_dict() for s in ctx.specs],
                "status": status,
                "artefact": None
                if ctx.artefact is None
                else {"version": ctx.artefact.artefact_version, "version_hash": ctx.artefact.version_hash},
            },
            indent=1,
        )
    )
    return status


def _tell(progress: Progress | None, family: str, stage: str, note: str = "") -> None:
    if progress is not None:
        progress.done(family, stage, note)


def planned_stages(families: Sequence[str], methods: Sequence[str], figures: bool) -> list[tuple[str, str]]:
    """The (family, stage) pairs :func:`run_family` will report for these families and methods."""
    out = [(f, m) for f in families for m in methods]
    return out + ([(f, "figures") for f in families] if figures else [])


def _figure_data(ctx: Context, raw: Path) -> dict[str, str]:
    st: dict[str, str] = {}
    fam, b = ctx.fam.name, ctx.budget
    jobs: list[tuple[str, Callable[[], Any]]] = []
    if fam == "a":
        jobs.append(("fig7", lambda: scenarios.fig7(ctx)))
        if ctx.artefact is not None:
            jobs.append(("fig8", lambda: scenarios.fig8(ctx)))
            jobs.append(("fig10", lambda: scenarios.fig10(ctx)))
    if fam in b.fig11_families:
        jobs.append(("fig11", lambda: _fig11(ctx)))
    for name, fn in jobs:
        t0 = time.perf_counter()
        try:
            data = fn()
        except Exception as exc:
            st[name] = f"failed: {exc!r}"
            ctx.log(f"[{fam}] {name} FAILED: {exc!r}\n{traceback.format_exc()}")
            continue
        (raw / f"{name}.json").write_text(json.dumps(_jsonable(data)))
        st[name] = "ok"
        ctx.log(f"[{fam}] {name} data ({time.perf_counter() - t0:.0f} s)")
    return st


def _fig11(ctx: Context) -> dict[str, Any]:
    out = {"evolution": ablation.evolution_curves(ctx)}
    if "piecewise" in ctx.methods:
        out["piecewise_curves"] = ctx.methods["piecewise"].info.get("curves", [])
    seed = ctx.cfg.reward.seed
    if "dcopilot_small" in ctx.methods:
        src = ablation.evolve_form(ctx, "boundary", seed)["selected"]["source"]
        out["unified_curves"] = ablation.small_build(ctx, src, "dcopilot_small")["curves_hyper"]
    return out
