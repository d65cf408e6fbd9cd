"""`python -m offline.evaluation transfer`: generated policies alone on the plant variants (issue 11).

For each plant of a family (its nominal scene, the training variants and the held-out ones), three specs
across the envelope (fewest servers at the lowest setpoint, the centre, most servers at the highest) x
``--seeds`` episodes of ``--days`` Tampa-summer days, every method on the same episodes:

- ``dcopilot``: the artefact under ``--models`` (its generated policy alone: no safety layer, no fallback);
- ``before``: the artefact under ``--compare`` (e.g. the previous build), when given;
- ``pid``: the tuned PI of the evaluation (gains from ``results/raw/<f>/pid.json`` when present);
- ``mpc``: the model-based optimum planning on that variant's own plant (``--mpc``; slow);
- ``maml``, ``pearl`` (``--meta-rl``): the evaluation's meta-trained baselines, MAML adapted on that plant
  (its adaptation experience is collected there), PEARL inferring its context from that plant's transitions.

Per plant and method: mean violation, worst step, share of steps out of band and the objective, with the
gap to MPC and to the PI. Mean violation hides short excursions, so the worst step and the out-of-band
share are printed beside it. Writes ``<out>/transfer_<f>.csv`` and ``.md`` and a PNG.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import DEFAULT_WORK_DIR as DEFAULT_BUILD_WORK
from offline.common.types import Spec
from offline.evaluation.base import ThetaController
from offline.evaluation.dcopilot import artefact_thetas
from offline.evaluation.figures import save_stamped
from offline.evaluation.pid import VectorPI, default_gains
from offline.evaluation.protocol import episodes, simulate
from offline.evaluation.provenance import ArtefactUsed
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


@dataclass(frozen=True)
class TransferSettings:
    """What one transfer run compares, on which plants, over which episodes."""

    models: Path = Path("models")
    compare: Path | None = None  # a second artefact root, reported as "before"
    results: Path = Path("results")  # the evaluation's results (the tuned PI's gains)
    split: str = "all"
    seeds: tuple[int, ...] = (0, 1)
    days: float = 3.0
    with_mpc: bool = False
    meta_rl: bool = False  # MAML (adapted on each plant) and PEARL (context inferred on each plant)
    budget: str = "full"  # the meta-RL baselines' budget (their meta-training comes from the cache)
    build_work: Path = Path(DEFAULT_BUILD_WORK)


def _meta_rl(family: str, s: TransferSettings, cache: Path) -> tuple[Any, Any] | None:
    """(context, PEARL method) of the evaluation's meta-trained baselines (cached; trained if absent)."""
    if not s.meta_rl:
        return None
    from offline.evaluation import pearl
    from offline.evaluation.budgets import get_budget
    from offline.evaluation.runner import make_context

    ctx = make_context(
        family, get_budget(s.budget), s.models, cache, Path(str(s.build_work).format(family=family))
    )
    return ctx, pearl.prepare(ctx)


def run_transfer(
    family: str, s: TransferSettings, cache: Path = Path("runs/eval_cache"), log: Any = print
) -> list[dict[str, Any]]:
    base = get_family(family)
    ew, ww = base.objective_weights
    specs, env_seeds = episodes(transfer_specs(base), s.seeds)
    arts = {"dcopilot": load_artefact(s.models / family)}
    if s.compare is not None:
        arts["before"] = load_artefact(s.compare / family)
    meta = _meta_rl(family, s, cache)
    rows: list[dict[str, Any]] = []
    for plant_name, split_name in plants_of(family, s.split):
        methods = {key: _artefact_controller(art, specs) for key, art in arts.items()}
        methods["pid"] = (base, VectorPI(base, pid_gains(family, s.results)))
        if meta is not None:
            from offline.evaluation import maml

            ctx, pearl_method = meta
            methods["maml"] = (ctx.fam, maml.on_plant(ctx, plant_name).make(specs))
            methods["pearl"] = (ctx.fam, pearl_method.make(specs))
        if s.with_mpc:
            from offline.evaluation.mpc import MPCController

            methods["mpc"] = (
                base,
                MPCController(base, ew=ew, ww=ww, horizon=16, block=16, replan=4, samples=48),
            )
        out: dict[str, dict[str, Any]] = {}
        for key, (fam, ctl) in methods.items():
            r = simulate(fam, specs, env_seeds, s.days, ctl, start_day=SUMMER_START_DAY, plant=plant_name)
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
        log(
            f"[{family}] {plant_name:<22} {split_name:<8} "
            + "  ".join(
                f"{k} {r['mean_violation']:.3f}/{r['worst_step']:.2f} C {100 * r.get('gap_pid', 0):+.1f} %"
                for k, r in out.items()
            )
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


def plot(rows: Sequence[dict[str, Any]], path: Path, stamp: str = "") -> None:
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
    save_stamped(plt, fig, path, stamp, dpi=110)


def write_family(
    family: str, s: TransferSettings, out: Path, cache: Path = Path("runs/eval_cache"), command: str = ""
) -> list[dict[str, Any]]:
    """Run one family and write ``transfer_<f>.csv``, ``.md`` (stamped with the artefact and command) and
    ``.png`` under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    rows = run_transfer(family, s, cache)
    with open(out / f"transfer_{family}.csv", "w", newline="") as fh:
        keys = sorted(
            {k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99
        )
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    art = load_artefact(s.models / family)
    made = "artefact " + ArtefactUsed(family, art.artefact_version, art.version_hash).short
    made += f"; made by `{command}`" if command else ""
    text = table(rows)
    (out / f"transfer_{family}.md").write_text(f"{text}\n\n_Made with {made}._\n")
    plot(rows, out / f"transfer_{family}.png", made.replace("`", ""))
    print(text)
    return rows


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
    p.add_argument(
        "--meta-rl",
        action="store_true",
        help="also MAML (adapted on each plant) and PEARL (context inferred there), meta-trained by the "
        "evaluation (read from --cache; trained first when absent)",
    )
    p.add_argument("--budget", default="full", choices=["quick", "full", "smoke"], help="meta-RL budget")
    p.add_argument("--cache", type=Path, default=Path("runs/eval_cache"), help="the evaluation's cache")
    p.add_argument("--out", type=Path, default=Path("results/transfer"))
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    seeds = tuple(int(x) for x in str(args.seeds).split(",") if x.strip())
    s = TransferSettings(
        models=args.models,
        compare=args.compare,
        results=args.results,
        split=args.split,
        seeds=seeds,
        days=args.days,
        with_mpc=args.mpc,
        meta_rl=args.meta_rl,
        budget=args.budget,
    )
    command = "python -m offline.evaluation transfer " + " ".join(shlex.quote(a) for a in (argv or []))
    for f in args.family:
        write_family(f, s, args.out, args.cache, command)
    return 0
