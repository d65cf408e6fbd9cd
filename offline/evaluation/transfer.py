"""`python -m offline.evaluation transfer`: generated policies alone on the plant variants (issue 11).

For each plant of a family (its nominal scene, the training variants and the held-out ones), three specs
across the envelope (fewest servers at the lowest setpoint, the centre, most servers at the highest) x
``--seeds`` episodes of ``--days`` Tampa-summer days, every method on the same episodes:

- ``dcopilot``: the artefact under ``--models`` (its generated policy alone: no safety layer, no fallback);
- ``before``: the artefact under ``--compare`` (e.g. the previous build), when given;
- ``pid``: the tuned PI of the evaluation (gains from ``results/raw/<f>/pid.json`` when present);
- ``mpc``: the model-based optimum planning on that variant's own plant (``--mpc``; slow).

Per plant and method: mean violation, worst step, share of steps out of band and the objective, with the
gap to MPC and to the PI. Mean violation hides short excursions, so the worst step and the out-of-band
share are printed beside it. Writes ``<out>/transfer_<f>.csv`` and ``.md`` and a PNG.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.types import Spec
from offline.evaluation.base import ThetaController
from offline.evaluation.dcopilot import artefact_thetas
from offline.evaluation.pid import VectorPI, default_gains
from offline.evaluation.protocol import episodes, simulate
from plant.spec import FamilySpec, get_family
from policy_artefact import Artefact, load_artefact

SUMMER_START_DAY = 180  # late June: the hottest, most humid weeks of the Tampa weather file
CORNERS = ((0.0, 0.0), (0.5, 0.5), (1.0, 1.0))  # (mu, psi) positions in the envelope, 0 = low, 1 = high


def transfer_specs(fam: FamilySpec) -> list[Spec]:
    """Low/low, centre, high/high of the envelope (humidity at its middle)."""
    out = []
    for m, p in CORNERS:
        mu = {v.name: v.low + m * (v.high - v.low) for v in fam.mu}
        psi = {v.name: v.low + p * (v.high - v.low) for v in fam.psi}
        if "humidity_setpoint" in psi:
            hv = next(v for v in fam.psi if v.name == "humidity_setpoint")
            psi["humidity_setpoint"] = 0.5 * (hv.low + hv.high)
        out.append(Spec.make(mu, psi))
    return out


def plants_of(family: str, split: str) -> list[tuple[str, str]]:
    """(plant, split) pairs: the nominal scene, then the family's variants of ``split``."""
    import plant

    rows = [("nominal", "nominal")]
    for s in ("train", "heldout"):
        if split in (s, "all"):
            rows += [(v.name, s) for v in plant.variants(s, family=family)]
    return rows


def pid_gains(family: str, results: Path) -> dict[str, float]:
    path = results / "raw" / family / "pid.json"
    if path.exists():
        return dict(json.loads(path.read_text())["info"]["gains"])
    return default_gains()


def _artefact_controller(art: Artefact, specs: Sequence[Spec]) -> tuple[FamilySpec, Any]:
    """The artefact's policy interface and a controller generating its policies at ``specs``."""
    fam = get_family(art.base_family).interface(bool(art.previous_actions), art.context_bounds)
    return fam, ThetaController(fam, art.spec, specs, lambda ss: artefact_thetas(art, ss))


def run_transfer(
    family: str,
    models: Path,
    compare: Path | None,
    results: Path,
    split: str,
    seeds: Sequence[int],
    days: float,
    with_mpc: bool,
    log: Any = print,
) -> list[dict[str, Any]]:
    base = get_family(family)
    ew, ww = base.objective_weights
    specs, env_seeds = episodes(transfer_specs(base), seeds)
    arts = {"dcopilot": load_artefact(models / family)}
    if compare is not None:
        arts["before"] = load_artefact(compare / family)
    rows: list[dict[str, Any]] = []
    for plant_name, split_name in plants_of(family, split):
        methods = {key: _artefact_controller(art, specs) for key, art in arts.items()}
        methods["pid"] = (base, VectorPI(base, pid_gains(family, results)))
        if with_mpc:
            from offline.evaluation.mpc import MPCController

            methods["mpc"] = (
                base,
                MPCController(base, ew=ew, ww=ww, horizon=16, block=16, replan=4, samples=48),
            )
        out: dict[str, dict[str, Any]] = {}
        for key, (fam, ctl) in methods.items():
            r = simulate(fam, specs, env_seeds, days, ctl, start_day=SUMMER_START_DAY, plant=plant_name)
            assert r.out_of_band is not None
            out[key] = {
                "family": family,
                "plant": plant_name,
                "split": split_name,
                "method": key,
                "mean_violation": float(r.temperature_violation.mean() + r.humidity_violation.mean()),
                "worst_step": float(r.max_temperature_violation.max()),
                "out_of_band": float(r.out_of_band.mean()),
                "objective": float(r.objective(ew, ww).mean()),
            }
        for key, row in out.items():
            for ref in ("mpc", "pid"):
                if ref in out and ref != key:
                    row[f"gap_{ref}"] = row["objective"] / out[ref]["objective"] - 1.0
            rows.append(row)
        d = out["dcopilot"]
        log(
            f"[{family}] {plant_name:<22} {split_name:<8} dcopilot mean {d['mean_violation']:.3f} worst "
            f"{d['worst_step']:.2f} out {100 * d['out_of_band']:.1f} % gap PI {100 * d.get('gap_pid', 0):+.1f} %"
            + (f" MPC {100 * d['gap_mpc']:+.1f} %" if "gap_mpc" in d else "")
        )
    return rows


def table(rows: Sequence[dict[str, Any]]) -> str:
    head = (
        "| family | plant | split | method | mean viol. | worst step | out of band | objective | vs PI | vs MPC |\n"
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    )
    lines = [head]
    for r in rows:

        def pct(k: str, r: dict[str, Any] = r) -> str:
            return f"{100 * r[k]:+.1f} %" if k in r else "—"

        lines.append(
            f"| {r['family']} | {r['plant']} | {r['split']} | {r['method']} | {r['mean_violation']:.3f} | "
            f"{r['worst_step']:.2f} | {100 * r['out_of_band']:.1f} % | {r['objective']:.4f} | {pct('gap_pid')} | "
            f"{pct('gap_mpc')} |"
        )
    return "\n".join(lines)


def plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plants = list(dict.fromkeys(r["plant"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    width = 0.8 / len(methods)
    x = np.arange(len(plants))
    for j, m in enumerate(methods):
        by = {r["plant"]: r for r in rows if r["method"] == m}
        axes[0].bar(x + j * width, [by[p]["worst_step"] for p in plants], width, label=m)
        axes[1].bar(x + j * width, [100 * by[p]["out_of_band"] for p in plants], width, label=m)
    for ax, title in zip(axes, ("worst step above/below the band (C)", "steps out of band (%)"), strict=True):
        ax.set_xticks(x + 0.4 - width / 2, plants, rotation=60, ha="right", fontsize=8)
        ax.set_title(title)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def register(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser("transfer", help="generated policies alone on the plant variants (issue 11)")
    p.add_argument("--family", action="append", required=True, help="repeatable")
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("--compare", type=Path, default=None, help="a second artefact root, reported as 'before'")
    p.add_argument("--results", type=Path, default=Path("results"), help="evaluation results (tuned PI)")
    p.add_argument("--split", choices=("train", "heldout", "all"), default="all")
    p.add_argument("--seeds", default="0,1", help="comma list of episode seeds")
    p.add_argument("--days", type=float, default=3.0)
    p.add_argument("--mpc", action="store_true", help="also the MPC on each plant (slow)")
    p.add_argument("--out", type=Path, default=Path("results/transfer"))
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in str(args.seeds).split(",") if s.strip()]
    for f in args.family:
        rows = run_transfer(
            f, args.models, args.compare, args.results, args.split, seeds, args.days, args.mpc
        )
        with open(args.out / f"transfer_{f}.csv", "w", newline="") as fh:
            keys = sorted(
                {k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99
            )
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
        text = table(rows)
        (args.out / f"transfer_{f}.md").write_text(text + "\n")
        plot(rows, args.out / f"transfer_{f}.png")
        print(text)
    return 0
