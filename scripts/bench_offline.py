"""Quality and makespan report of the committed offline artefacts (a benchmark report, not a test).

    .venv/bin/python scripts/bench_offline.py [models] [--json]
    .venv/bin/python scripts/bench_offline.py --distill-ablation a [WORK_DIR]  # the build's pools (runs/build_a)

Reads ``models/<family>/manifest.json`` and ``evaluation.json`` and prints, per family: the held-out
figures of the hypernetwork and the CPN over the distillation seeds (mean and worst spec), their gaps to
experts retrained at held-out specs, the expert quality against the best constant action, the bars of
issue 3, and the makespan per stage.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

BARS = {"mean_viol": 0.2, "worst_viol": 0.5, "gap_viol": 0.05, "hum": 0.5, "obj_gap": 0.03}


def _seed_stats(ev: dict, kind: str) -> dict:
    s = ev["summary"]
    ks = [k for k in s if k.startswith(kind + "_s")]
    vr = ev.get("vs_retrained_expert", {})
    gaps = [vr[k] for k in ks if k in vr]
    return {
        "seeds": len(ks),
        "mean_viol": float(np.mean([s[k]["mean_temperature_violation"] for k in ks])),
        "mean_viol_worst_seed": float(np.max([s[k]["mean_temperature_violation"] for k in ks])),
        "worst_viol": float(np.max([s[k]["worst_temperature_violation"] for k in ks])),
        "mean_hum": float(np.mean([s[k]["mean_humidity_violation"] for k in ks])),
        "worst_hum": float(np.max([s[k]["worst_humidity_violation"] for k in ks])),
        "mae": float(np.mean([s[k]["mean_temperature_mae"] for k in ks])),
        "pue": float(np.mean([s[k]["mean_pue"] for k in ks])),
        "wue": float(np.mean([s[k]["mean_wue"] for k in ks])),
        "gap_viol_mean": float(np.mean([g["mean_violation_gap"] for g in gaps])) if gaps else float("nan"),
        "gap_viol_worst": float(np.max([g["worst_violation_gap"] for g in gaps])) if gaps else float("nan"),
        "gap_obj_mean": float(np.mean([g["mean_objective_gap_rel"] for g in gaps])) if gaps else float("nan"),
        "gap_obj_worst": float(np.max([g["worst_objective_gap_rel"] for g in gaps]))
        if gaps
        else float("nan"),
        "obj_metric": gaps[0]["objective_metric"] if gaps else "",
    }


def family_report(folder: Path) -> dict:
    m = json.loads((folder / "manifest.json").read_text())
    ev = json.loads((folder / "evaluation.json").read_text())
    out = {"family": m["family"], "timings": m["timings"], "budgets": m["build"]["budgets"]}
    out["n_heldout"] = len(ev["heldout_specs"])
    out["hyper"] = _seed_stats(ev, "hyper")
    out["cpn"] = _seed_stats(ev, "cpn")
    out["random"] = ev["summary"]["random"]
    vr = ev.get("vs_retrained_expert", {})
    out["n_oracle"] = vr.get("n_specs", 0)
    out["oracle_expert"] = vr.get("expert", {})
    out["experts"] = m["evaluation"]["experts"]
    out["reward_form"] = m["reward_form"]["source"]
    h = out["hyper"]
    out["bars"] = {
        "mean_viol<=0.2": h["mean_viol"] <= BARS["mean_viol"],
        "worst_viol<=0.5": h["worst_viol"] <= BARS["worst_viol"],
        "gap_to_expert<=0.05": h["gap_viol_worst"] <= BARS["gap_viol"],
        "humidity<=0.5": h["worst_hum"] <= BARS["hum"],
        "objective_within_3%": abs(h["gap_obj_mean"]) <= BARS["obj_gap"],
    }
    return out


def markdown(reps: list[dict]) -> str:
    lines = [
        "| family | policy | held-out mean viol (C) | worst spec (C) | hum viol mean / worst (%RH) | "
        "viol gap to retrained expert mean / worst (C) | objective gap mean / worst | MAE (C) | PUE | WUE |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in reps:
        for kind, name in (("hyper", "HyperNet"), ("cpn", "CPN")):
            s = r[kind]
            lines.append(
                f"| {r['family']} | {name} ({s['seeds']} seeds) | {s['mean_viol']:.3f} | {s['worst_viol']:.3f} | "
                f"{s['mean_hum']:.2f} / {s['worst_hum']:.2f} | {s['gap_viol_mean']:+.3f} / {s['gap_viol_worst']:+.3f} | "
                f"{100 * s['gap_obj_mean']:+.2f}% / {100 * s['gap_obj_worst']:+.2f}% ({s['obj_metric']}) | "
                f"{s['mae']:.3f} | {s['pue']:.4f} | {s['wue']:.3f} |"
            )
        o, rd = r["oracle_expert"], r["random"]
        if o:
            lines.append(
                f"| {r['family']} | retrained expert ({r['n_oracle']} specs) | {o['mean_temperature_violation']:.3f} | "
                f"{o['worst_temperature_violation']:.3f} | {o['mean_humidity_violation']:.2f} / "
                f"{o['worst_humidity_violation']:.2f} | | | {o['mean_temperature_mae']:.3f} | {o['mean_pue']:.4f} | "
                f"{o['mean_wue']:.3f} |"
            )
        lines.append(
            f"| {r['family']} | random | {rd['mean_temperature_violation']:.3f} | "
            f"{rd['worst_temperature_violation']:.3f} | {rd['mean_humidity_violation']:.2f} / "
            f"{rd['worst_humidity_violation']:.2f} | | | {rd['mean_temperature_mae']:.3f} | {rd['mean_pue']:.4f} | "
            f"{rd['mean_wue']:.3f} |"
        )
    lines += [
        "",
        "| family | grid experts | SLA misses | expert mean viol (C) | expert objective vs best constant |",
    ]
    lines.append("| --- | --- | --- | --- | --- |")
    for r in reps:
        e = r["experts"]
        lines.append(
            f"| {r['family']} | {e['n']} | {len(e['sla_failed'])} | {e['mean_violation']:.3f} | "
            f"{100 * e['mean_objective_vs_const']:+.2f}% |"
        )
    lines += ["", "| family | " + " | ".join(BARS_NAMES) + " |", "| --- |" + " --- |" * len(BARS_NAMES)]
    for r in reps:
        lines.append(
            f"| {r['family']} | " + " | ".join("yes" if v else "**no**" for v in r["bars"].values()) + " |"
        )
    stages = []
    for r in reps:
        stages += [k for k in r["timings"] if k not in stages]
    lines += ["", "| stage (s) | " + " | ".join(r["family"] for r in reps) + " |"]
    lines.append("| --- |" + " ---: |" * len(reps))
    for k in stages:
        lines.append(f"| {k} | " + " | ".join(f"{r['timings'].get(k, 0):.0f}" for r in reps) + " |")
    return "\n".join(lines)


BARS_NAMES = [
    "mean viol <= 0.2 C",
    "worst <= 0.5 C",
    "<= expert + 0.05 C",
    "hum <= 0.5 %RH",
    "obj within 3 %",
]


def distill_ablation(family: str, work: Path, epochs: int = 100) -> list[dict]:
    """What the rollout choices buy: distil seed 0 from (1) clean expert rollouts only and (2) clean + noisy
    rollouts, without DAgger, from the build's saved pools (``runs/build_<f>/``), and evaluate both on the
    artefact's held-out specs (the shipped model adds one DAgger round to (2))."""
    from offline.common.config import read_config
    from offline.common.policy import main_policy_spec
    from offline.common.types import Spec
    from offline.executors import LocalExecutor
    from offline.stages import distill
    from offline.stages.evaluate import aggregate, evaluate_policies, hyper_thetas, theta_factory
    from offline.stages.rollouts import Pool
    from plant.spec import get_family
    from policy_artefact import normalise_spec

    fam = get_family(family)
    art = Path("models") / family
    cfg = read_config(art / "resolved_config.yaml")
    pool = Pool.from_arrays(np.load(work / "pool.npz"))
    vpool = Pool.from_arrays(np.load(work / "val_pool.npz"))
    keep = pool.noise_std == 0
    clean = Pool.from_arrays({k: v[keep] for k, v in pool.arrays().items()})
    data = distill.DistillData.of(fam, pool, vpool, cfg.distill.model_copy(update={"epochs": epochs}))
    tasks = [distill.DistillTask(data, "hyper", 0, pool=p) for p in (clean, pool)]
    with LocalExecutor(2) as ex:
        res = ex.map(distill.train_model, tasks, "ablation")
    ev = json.loads((art / "evaluation.json").read_text())
    held = [Spec.from_dict(d) for d in ev["heldout_specs"]]
    e_n = normalise_spec(np.stack([h.vector() for h in held]), data.low, data.high)
    mspec = main_policy_spec(fam, cfg.distill.main_hidden)
    pols = {
        name: theta_factory(hyper_thetas(r.state, r.config, mspec, len(fam.mu), len(fam.psi), e_n), mspec)
        for name, r in zip(("clean rollouts only", "clean + noisy rollouts"), res, strict=True)
    }
    rows = evaluate_policies(fam, held, pols, cfg)
    out = []
    for (name, rr), r in zip(rows.items(), res, strict=True):
        out.append({"variant": name, "n_train": r.n_train, "best_val_nll": r.best_val_nll, **aggregate(rr)})
    shipped = ev["summary"]["hyper_s0"]
    out.append(
        {"variant": "clean + noisy + 1 DAgger round (shipped)", "best_val_nll": float("nan"), **shipped}
    )
    return out


def main(argv: list[str]) -> int:
    if argv[:1] == ["--distill-ablation"]:
        from offline.common.config import DEFAULT_WORK_DIR

        fam = argv[1]
        work = Path(argv[2]) if len(argv) > 2 else Path(DEFAULT_WORK_DIR.format(family=fam))
        for r in distill_ablation(fam, work):
            print(
                f"| {fam} | {r['variant']} | {r.get('n_train', '')} | {r['mean_temperature_violation']:.3f} | "
                f"{r['worst_temperature_violation']:.3f} | {r['mean_temperature_mae']:.3f} | "
                f"{r['mean_hvac_energy']:.1f} | {r['mean_water']:.0f} |"
            )
        return 0
    root = Path(argv[0]) if argv and not argv[0].startswith("--") else Path("models")
    reps = [family_report(p) for p in sorted(root.iterdir()) if (p / "manifest.json").is_file()]
    if "--json" in argv:
        print(json.dumps(reps, indent=1))
    else:
        print(markdown(reps))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
