"""Stage 3 (paper step 6): one PPO expert per spec with the selected reward form, plus the quality table
against the best constant action found by search at the same spec. An expert that misses its SLA is
retrained (new seed, 1.5x the steps) up to ``experts.retries`` times; one that still misses it is flagged
``sla_met=False`` in the table and reported by the build (and excluded from distillation unless
``experts.distil_failed`` is set)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import BaselineSearchConfig, BuildConfig, ObjectiveConfig, SlaConfig
from offline.common.types import Log, Spec
from offline.executors import Executor
from offline.stages.simulate import MetricRow, best_constant_action
from offline.stages.train import PPOResult, PPOTask, train_ppo
from plant.spec import FamilySpec, get_family


def train_experts(
    family: FamilySpec,
    specs: Sequence[Spec],
    source: str,
    cfg: BuildConfig,
    executor: Executor,
    desc: str = "experts",
    seed_offset: int = 0,
    log: Log = print,
) -> list[PPOResult]:
    """One expert per spec; those that miss the SLA are retrained up to ``experts.retries`` times."""
    ec = cfg.experts
    base_seed = cfg.seed * 10000 + seed_offset
    steps = ec.total_steps
    tasks = [PPOTask.of(cfg, family.name, s, source, steps, base_seed + i, i) for i, s in enumerate(specs)]
    results: list[PPOResult] = executor.map(train_ppo, tasks, desc=desc)
    for attempt in range(ec.retries):
        failed = [i for i, r in enumerate(results) if not r.eval["sla_met"]]
        if not failed:
            break
        log(f"  {len(failed)} {desc} missed the SLA; retraining (attempt {attempt + 2})")
        steps = int(steps * 1.5)
        retry = [
            PPOTask.of(cfg, family.name, specs[i], source, steps, base_seed + 5000 * (attempt + 1) + i, i)
            for i in failed
        ]
        r: PPOResult
        for r in executor.map(train_ppo, retry, desc=f"{desc} retrain"):
            i = r.tag
            old = results[i]
            r.attempts = old.attempts + 1
            r.train_s += old.train_s
            # keep the better of the two (SLA first, then objective)
            better = (r.eval["sla_met"], -r.eval["objective"]) > (
                old.eval["sla_met"],
                -old.eval["objective"],
            )
            results[i] = r if better else replace(old, attempts=r.attempts, train_s=r.train_s)
    return results


@dataclass(frozen=True)
class ConstantSearchTask:
    """Worker item of :func:`constant_search`: the search settings of a build at one spec."""

    family: str
    spec: Spec
    search: BaselineSearchConfig
    objective: ObjectiveConfig
    sla: SlaConfig
    days: float
    seed: int
    plant: str = "nominal"  # the build's reference plant, env.plants[0]


def constant_search(task: ConstantSearchTask) -> tuple[np.ndarray, MetricRow]:
    """Worker task: :func:`best_constant_action` at ``task.spec``."""
    fam = get_family(task.family)
    return best_constant_action(
        fam, task.spec, task.search, task.objective, task.sla, task.days, task.seed, plant=task.plant
    )


@dataclass(frozen=True)
class QualityTable:
    """Each grid expert against the best constant action at its spec (``quality_table.csv`` rows)."""

    rows: list[dict[str, Any]]

    @property
    def failed(self) -> list[str]:
        """Specs whose expert misses the SLA (after retraining)."""
        return [r["spec"] for r in self.rows if not r["expert_sla_met"]]


def quality_table(
    family: FamilySpec,
    specs: Sequence[Spec],
    experts: Sequence[PPOResult],
    cfg: BuildConfig,
    executor: Executor | None = None,
) -> QualityTable:
    """Each expert's violation/objective at its own spec against the best constant action there."""
    tasks = [
        ConstantSearchTask(
            family.name,
            s,
            cfg.experts.baseline_search,
            cfg.objective,
            cfg.sla,
            float(cfg.env.eval_days),
            cfg.env.eval_seed,
            plant=cfg.env.plants[0],
        )
        for s in specs
    ]
    consts = executor.map(constant_search, tasks, "constant-action search") if executor else None
    rows = []
    for k, (s, e) in enumerate(zip(specs, experts, strict=True)):
        a, base = consts[k] if consts else constant_search(tasks[k])
        ev = e.eval
        rel = (ev["objective"] - base["objective"]) / max(abs(base["objective"]), 1e-9)
        row = {
            "spec": s.key(),
            **{f"mu.{k}": v for k, v in s.mu},
            **{f"psi.{k}": v for k, v in s.psi},
            "expert_temperature_violation": ev["temperature_violation"],
            "expert_humidity_violation": ev["humidity_violation"],
            "expert_objective": ev["objective"],
            "expert_pue": ev["pue"],
            "expert_wue": ev["wue"],
            "expert_sla_met": ev["sla_met"],
            "const_temperature_violation": base["temperature_violation"],
            "const_humidity_violation": base["humidity_violation"],
            "const_objective": base["objective"],
            "const_pue": base["pue"],
            "const_wue": base["wue"],
            "objective_vs_const": rel,
            "const_action": ";".join(f"{x:.3f}" for x in family.action_to_physical(a)),
            "attempts": e.attempts,
            "train_s": e.train_s,
            "steps": e.steps,
        }
        rows.append(row)
    return QualityTable(rows)


def write_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> None:
    if not rows:
        Path(path).write_text("")
        return
    keys = list(rows[0])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def format_quality(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = [
        f"{'spec':44s} {'viol C':>7s} {'hum %RH':>7s} {'obj':>8s} {'const viol':>10s} {'const hum':>9s} "
        f"{'const obj':>9s} {'vs const':>8s} sla",
    ]
    for r in rows:
        lines.append(
            f"{r['spec']:44s} {r['expert_temperature_violation']:7.3f} {r['expert_humidity_violation']:7.3f} "
            f"{r['expert_objective']:8.4f} {r['const_temperature_violation']:10.3f} "
            f"{r['const_humidity_violation']:9.3f} {r['const_objective']:9.4f} "
            f"{100 * r['objective_vs_const']:+7.2f}% {'ok' if r['expert_sla_met'] else 'MISS'}"
        )
    return "\n".join(lines)
