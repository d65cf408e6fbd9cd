"""Metrics over episodes and the Table I analogue (Markdown + CSV, best in bold), plus the bars table.

Raw results: ``<out>/raw/<family>/<method>.json`` with ``{"key", "label", "info", "rows", ...}``; one row per
(held-out spec, seed) episode (see ``protocol.Rollout.rows``). Spread is over seeds: each seed's mean over
specs, then mean and standard deviation across seeds. Worst case: the largest episode-mean violation.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant.spec import FAMILIES

METRICS = (
    "temperature_violation",
    "humidity_violation",
    "temperature_mae",
    "pue",
    "wue",
    "objective",
    "hvac_energy",
    "water",
)
ORDER = (
    "pid",
    "fixed_drl",
    "cpn",
    "abl",
    "maml",
    "pearl",
    "piecewise",
    "dcopilot_small",
    "dcopilot",
    "oracle",
    "mpc",
)
ZERO_SHOT = ("pid", "fixed_drl", "cpn", "abl")
# a method's training and adaptation cost, copied from its record's info when it has them (maml, pearl)
COST_KEYS = ("meta_train_s", "meta_env_steps", "adapt_experience_steps", "adapt_grad_steps", "adapt_s_mean")
VIOLATION_BAR = 0.2  # C
HUMIDITY_BAR = 1.0  # %RH (0.2 of the 5 %RH band, as 0.2 C is of the 1 C band)
OBJECTIVE_BAR = 0.03  # relative to the oracle
# Table I columns per family: (metric, format)
CELLS = {
    "a": (("temperature_violation", "{:.3f}"), ("pue", "{:.4f}")),
    "b": (("temperature_violation", "{:.3f}"), ("pue", "{:.4f}")),
    "c": (("temperature_violation", "{:.3f}"), ("humidity_violation", "{:.3f}"), ("pue", "{:.4f}")),
    "d": (("temperature_violation", "{:.3f}"), ("wue", "{:.4f}")),
    "e": (("temperature_violation", "{:.3f}"), ("pue", "{:.4f}"), ("wue", "{:.4f}")),
}
HEADERS = {"a": "(a) s1/o1", "b": "(b) s1/o1", "c": "(c) s1/s2/o1", "d": "(d) s1/o2", "e": "(e) s1/o1/o2"}


def objective_key(family: str) -> str:
    """The bar's objective: HVAC energy (o1), water (o2), the build's weighted objective (o1 + o2)."""
    return {"energy": "hvac_energy", "water": "water"}.get(FAMILIES[family].objective, "objective")


def load_raw(out: Path) -> dict[str, dict[str, dict[str, Any]]]:
    """family -> method -> raw result."""
    res: dict[str, dict[str, dict[str, Any]]] = {}
    for p in sorted((out / "raw").glob("*/*.json")):
        d = json.loads(p.read_text())
        if not isinstance(d, dict) or "key" not in d or "rows" not in d:
            continue
        res.setdefault(p.parent.name, {})[d["key"]] = d
    return res


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    seeds = sorted({r["seed"] for r in rows})
    out: dict[str, Any] = {
        "n_specs": len({r["spec"] for r in rows}),
        "n_seeds": len(seeds),
        "n_episodes": len(rows),
    }
    for m in METRICS:
        per_seed = [np.mean([r[m] for r in rows if r["seed"] == s]) for s in seeds]
        out[m] = float(np.mean(per_seed))
        out[f"{m}_std"] = float(np.std(per_seed))
    out["worst_temperature_violation"] = float(max(r["temperature_violation"] for r in rows))
    out["worst_humidity_violation"] = float(max(r["humidity_violation"] for r in rows))
    out["max_instant_violation"] = float(max(r["max_temperature_violation"] for r in rows))
    return out


def paired_gap(
    rows: Sequence[Mapping[str, Any]], ref: Sequence[Mapping[str, Any]], key: str
) -> dict[str, float] | None:
    """Relative objective gap of ``rows`` to ``ref`` on the episodes both ran (mean and worst), and the
    violation difference."""
    idx = {(r["spec"], r["seed"]): r for r in rows}
    pairs = [(idx[(q["spec"], q["seed"])], q) for q in ref if (q["spec"], q["seed"]) in idx]
    if not pairs:
        return None
    rel = [(p[key] - q[key]) / max(abs(q[key]), 1e-9) for p, q in pairs]
    dv = [p["temperature_violation"] - q["temperature_violation"] for p, q in pairs]
    return {
        "mean": float(np.mean(rel)),
        "worst": float(np.max(rel)),
        "violation_diff": float(np.mean(dv)),
        "n": len({q["spec"] for _, q in pairs}),
    }


def summary_table(raw: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[dict[str, Any]]:
    rows = []
    for fam in sorted(raw):
        ms = raw[fam]
        key = objective_key(fam)
        for mk in [m for m in ORDER if m in ms] + sorted(set(ms) - set(ORDER)):
            r = ms[mk]
            s = summarise(r["rows"])
            row = {"family": fam, "method": mk, "label": r["label"], **s}
            for ref in ("oracle", "mpc"):
                g = paired_gap(r["rows"], ms[ref]["rows"], key) if ref in ms and mk != ref else None
                row[f"gap_{ref}_mean"] = None if g is None else g["mean"]
                row[f"gap_{ref}_worst"] = None if g is None else g["worst"]
                row[f"viol_diff_{ref}"] = None if g is None else g["violation_diff"]
                row[f"gap_{ref}_n"] = None if g is None else g["n"]
            row["objective_metric"] = key
            info = r.get("info") or {}
            for k in COST_KEYS:  # the meta-RL baselines' training and adaptation cost
                row[k] = info.get(k)
            rows.append(row)
    return rows


def _best(vals: Mapping[str, float]) -> set[str]:
    if not vals:
        return set()
    lo = min(vals.values())
    return {k for k, v in vals.items() if v <= lo + 1e-12}


def table1(summary: Sequence[Mapping[str, Any]], raw: Mapping[str, Any]) -> tuple[str, list[list[str]]]:
    """Markdown and CSV rows of the Table I analogue. Bold: the lowest violation among deployable methods;
    the lowest objective among deployable methods whose temperature violation is <= VIOLATION_BAR (and
    humidity violation <= HUMIDITY_BAR)."""
    fams = [f for f in FAMILIES if f in raw]
    by = {(r["family"], r["method"]): r for r in summary}
    methods = [m for m in ORDER if any((f, m) in by for f in fams)]
    methods += sorted({m for (_, m) in by} - set(methods))
    bold: dict[tuple[str, str, str], bool] = {}
    for f in fams:
        dep = [m for m in methods if (f, m) in by and raw[f][m].get("deployable", True)]
        for metric, fmt in CELLS[f]:
            # compare the displayed (rounded) values, so equal-looking cells are bold together
            ok = [
                m
                for m in dep
                if metric.endswith("violation")
                or (
                    by[(f, m)]["temperature_violation"] <= VIOLATION_BAR
                    and by[(f, m)]["humidity_violation"] <= HUMIDITY_BAR
                )
            ]
            cand = {m: float(fmt.format(by[(f, m)][metric])) for m in ok}
            for m in _best(cand):
                bold[(f, m, metric)] = True
    md = ["| Method | " + " | ".join(HEADERS[f] for f in fams) + " |", "| --- |" + " --- |" * len(fams)]
    csv_rows = [["method", *[HEADERS[f] for f in fams]]]
    for m in methods:
        label = next(by[(f, m)]["label"] for f in fams if (f, m) in by)
        cells, plain = [], []
        for f in fams:
            if (f, m) not in by:
                cells.append("n/a")
                plain.append("")
                continue
            r = by[(f, m)]
            parts, pparts = [], []
            for metric, fmt in CELLS[f]:
                v = fmt.format(r[metric])
                pparts.append(v)
                parts.append(f"**{v}**" if bold.get((f, m, metric)) else v)
            sub = (
                ""
                if r["n_specs"] >= max(by[(f, x)]["n_specs"] for x in methods if (f, x) in by)
                else f" ({r['n_specs']} specs)"
            )
            cells.append("/".join(parts) + sub)
            plain.append("/".join(pparts) + sub)
        md.append(f"| {label} | " + " | ".join(cells) + " |")
        csv_rows.append([label, *plain])
    return "\n".join(md), csv_rows


def mae_table(summary: Sequence[Mapping[str, Any]]) -> str:
    """Temperature MAE to the setpoint (C), mean +- spread over seeds; lowest deployable value in bold."""
    fams = sorted({r["family"] for r in summary})
    by = {(r["family"], r["method"]): r for r in summary}
    methods = [m for m in ORDER if any((f, m) in by for f in fams)]
    best = {}
    for f in fams:
        vals = {m: round(by[(f, m)]["temperature_mae"], 3) for m in methods if (f, m) in by and m != "mpc"}
        best[f] = min(vals.values()) if vals else None
    md = ["| Method | " + " | ".join(f"({f}) MAE C" for f in fams) + " |", "| --- |" + " --- |" * len(fams)]
    for m in methods:
        label = next(by[(f, m)]["label"] for f in fams if (f, m) in by)
        cells = []
        for f in fams:
            r = by.get((f, m))
            if r is None:
                cells.append("n/a")
                continue
            v = f"{r['temperature_mae']:.3f}"
            v = f"**{v}**" if m != "mpc" and round(r["temperature_mae"], 3) == best[f] else v
            cells.append(f"{v} +- {r['temperature_mae_std']:.3f}")
        md.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(md)


def adaptation_cost(r: Mapping[str, Any], zero_shot: bool) -> str:
    """What a new specification costs a method before it serves: nothing for the zero-shot methods; for
    the meta-RL baselines their experience and gradient steps on that spec (meta-training beside)."""
    if r.get("meta_train_s") is not None:
        grads = int(r.get("adapt_grad_steps") or 0)
        return (
            f"{int(r.get('adapt_experience_steps') or 0)} steps of experience, {grads} gradient "
            f"step{'s' if grads != 1 else ''} ({float(r.get('adapt_s_mean') or 0.0):.1f} s); meta-training "
            f"{float(r['meta_train_s']) / 60:.0f} min, {int(r.get('meta_env_steps') or 0):,} env steps"
        )
    if r["method"] == "mpc":
        return "a model of the plant (reference)"
    return "none (zero-shot)" if zero_shot else "a policy trained per spec"


def worst_and_cost_table(
    summary: Sequence[Mapping[str, Any]], raw: Mapping[str, Mapping[str, Mapping[str, Any]]]
) -> str:
    """Table I's companion: per family and method the mean and worst violation, the objective, PUE/WUE
    and what a new specification costs (the paper compares adaptation cost with MAML and PEARL)."""
    md = [
        "| family | method | temp. viol. C: mean / worst episode / worst step | hum. viol. %RH: mean / worst episode | objective | PUE | WUE L/kWh | cost of a new spec |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in summary:
        rec = raw[r["family"]][r["method"]]
        md.append(
            f"| {r['family']} | {r['label']} | {r['temperature_violation']:.3f} / {r['worst_temperature_violation']:.3f} / "
            f"{r['max_instant_violation']:.2f} | "
            f"{r['humidity_violation']:.3f} / {r['worst_humidity_violation']:.3f} | {r['objective']:.4f} | "
            f"{r['pue']:.4f} | {r['wue']:.4f} | {adaptation_cost(r, bool(rec.get('zero_shot', True)))} |"
        )
    return "\n".join(md)


def bars(summary: Sequence[Mapping[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    """The issue's bars per family, with PASS/FAIL."""
    by = {(r["family"], r["method"]): r for r in summary}
    out = []
    for f in sorted({r["family"] for r in summary}):
        d = by.get((f, "dcopilot"))
        if d is None:
            continue
        zs = {m: by[(f, m)]["temperature_violation"] for m in ZERO_SHOT if (f, m) in by}
        lowest = not zs or d["temperature_violation"] <= min(zs.values()) + 1e-12
        g = d.get("gap_oracle_mean")
        out.append(
            {
                "family": f,
                "dcopilot_violation": d["temperature_violation"],
                "dcopilot_worst_violation": d["worst_temperature_violation"],
                "best_zero_shot": min(zs, key=lambda m: zs[m]) if zs else None,
                "best_zero_shot_violation": min(zs.values()) if zs else None,
                "lowest_zero_shot_violation": lowest,
                "violation_le_0.2": d["temperature_violation"] <= VIOLATION_BAR,
                "objective_metric": d["objective_metric"],
                "gap_to_oracle": g,
                "oracle_specs": d.get("gap_oracle_n"),
                "within_3pct_of_oracle": None if g is None else g <= OBJECTIVE_BAR,
                "gap_to_mpc": d.get("gap_mpc_mean"),
                "mpc_specs": d.get("gap_mpc_n"),
            }
        )

    def pf(x: Any) -> str:
        return "n/a" if x is None else ("PASS" if x else "FAIL")

    def pct(x: Any) -> str:
        return "n/a" if x is None else f"{100 * x:+.2f} %"

    md = [
        "| family | DCoPilot viol. (mean / worst) C | lowest of zero-shot? | viol <= 0.2 C | objective gap to oracle | within 3 %? | gap to MPC |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in out:
        other = (
            ""
            if r["best_zero_shot"] is None
            else f" (best other: {r['best_zero_shot']} {r['best_zero_shot_violation']:.3f})"
        )
        md.append(
            f"| {r['family']} | {r['dcopilot_violation']:.3f} / {r['dcopilot_worst_violation']:.3f} | "
            f"{pf(r['lowest_zero_shot_violation'])}{other} | {pf(r['violation_le_0.2'])} | "
            f"{pct(r['gap_to_oracle'])} ({r['objective_metric']}, {r['oracle_specs']} specs) | "
            f"{pf(r['within_3pct_of_oracle'])} | {pct(r['gap_to_mpc'])} ({r['mpc_specs']} specs) |"
        )
    return "\n".join(md), out


def write_csv(rows: Sequence[Mapping[str, Any]] | Sequence[Sequence[str]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        dicts = [r for r in rows if isinstance(r, Mapping)]
        if rows and len(dicts) == len(rows):
            w = csv.DictWriter(f, fieldnames=list(dicts[0]))
            w.writeheader()
            for r in dicts:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
        else:
            csv.writer(f).writerows(rows)


def detail_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """Mean +- spread over seeds and worst case per method and family."""
    md = [
        "| family | method | specs x seeds | temp. viol. C (mean +- sd; worst) | hum. viol. %RH | MAE C | PUE | WUE L/kWh | gap to oracle | gap to MPC |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def pct(x: Any) -> str:
        return "" if x is None else f"{100 * x:+.2f} %"

    for r in summary:
        md.append(
            f"| {r['family']} | {r['label']} | {r['n_specs']} x {r['n_seeds']} | "
            f"{r['temperature_violation']:.3f} +- {r['temperature_violation_std']:.3f}; {r['worst_temperature_violation']:.3f} | "
            f"{r['humidity_violation']:.3f} | {r['temperature_mae']:.3f} +- {r['temperature_mae_std']:.3f} | "
            f"{r['pue']:.4f} +- {r['pue_std']:.4f} | {r['wue']:.4f} +- {r['wue_std']:.4f} | "
            f"{pct(r['gap_oracle_mean'])} | {pct(r['gap_mpc_mean'])} |"
        )
    return "\n".join(md)
