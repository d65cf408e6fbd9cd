"""Stage 3 (paper step 6): one PPO expert per spec with the selected reward form, plus the quality table
against the best constant action found by search at the same spec. An expert that misses its SLA is
retrained (new seed, 1.5x the steps) up to ``experts.retries`` times; one that still misses it is flagged
``sla_met=False`` in the table and reported by the build (and excluded from distillation unless
``experts.distil_failed`` is set)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from offline.common.types import Spec
from offline.executors import Executor
from offline.stages.simulate import best_constant_action
from offline.stages.train import train_ppo
from plant.spec import FamilySpec


def _item(family: FamilySpec, spec: Spec, source: str, cfg: Mapping[str, Any], seed: int, steps: int, tag):
    ec = cfg["experts"]
    return {
        "family": family.name,
        "spec": spec.as_dict(),
        "reward_source": source,
        "steps": int(steps),
        "n_envs": int(ec["n_envs"]),
        "ppo": dict(ec["ppo"]),
        "seed": int(seed),
        "days": float(cfg["env"]["days"]),
        "eval_days": float(cfg["env"]["eval_days"]),
        "eval_seed": int(cfg["env"]["eval_seed"]),
        "eval_episodes": 2,
        "cfg": dict(cfg),
        "tag": tag,
    }


def train_experts(
    family: FamilySpec,
    specs: Sequence[Spec],
    source: str,
    cfg: Mapping[str, Any],
    executor: Executor,
    desc: str = "experts",
    seed_offset: int = 0,
    log=print,
) -> list[dict[str, Any]]:
    ec = cfg["experts"]
    base_seed = int(cfg["seed"]) * 10000 + seed_offset
    steps = int(ec["total_steps"])
    items = [_item(family, s, source, cfg, base_seed + i, steps, i) for i, s in enumerate(specs)]
    results = executor.map(train_ppo, items, desc=desc)
    for r in results:
        r["attempts"] = 1
    for attempt in range(int(ec["retries"])):
        failed = [i for i, r in enumerate(results) if not r["eval"]["sla_met"]]
        if not failed:
            break
        log(f"  {len(failed)} {desc} missed the SLA; retraining (attempt {attempt + 2})")
        steps = int(steps * 1.5)
        retry = [
            _item(family, specs[i], source, cfg, base_seed + 5000 * (attempt + 1) + i, steps, i)
            for i in failed
        ]
        for r in executor.map(train_ppo, retry, desc=f"{desc} retrain"):
            i = r["tag"]
            old = results[i]
            r["attempts"] = old["attempts"] + 1
            r["train_s"] += old["train_s"]
            # keep the better of the two (SLA first, then objective)
            better = (r["eval"]["sla_met"], -r["eval"]["objective"]) > (
                old["eval"]["sla_met"],
                -old["eval"]["objective"],
            )
            results[i] = r if better else {**old, "attempts": r["attempts"], "train_s": r["train_s"]}
    return results


def constant_search(item: Mapping[str, Any]) -> tuple[Any, dict[str, float]]:
    """Worker task: :func:`best_constant_action` at ``item["spec"]``."""
    from plant.spec import get_family

    fam = get_family(item["family"])
    return best_constant_action(fam, Spec.from_dict(item["spec"]), item["cfg"], seed=int(item["seed"]))


def quality_table(
    family: FamilySpec,
    specs: Sequence[Spec],
    experts: Sequence[dict[str, Any]],
    cfg: Mapping[str, Any],
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Each expert's violation/objective at its own spec against the best constant action there."""
    items = [
        {"family": family.name, "spec": s.as_dict(), "cfg": dict(cfg), "seed": int(cfg["env"]["eval_seed"])}
        for s in specs
    ]
    consts = executor.map(constant_search, items, "constant-action search") if executor else None
    rows = []
    for k, (s, e) in enumerate(zip(specs, experts, strict=True)):
        a, base = consts[k] if consts else constant_search(items[k])
        ev = e["eval"]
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
            "attempts": e.get("attempts", 1),
            "train_s": e["train_s"],
            "steps": e["steps"],
        }
        rows.append(row)
    return rows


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
