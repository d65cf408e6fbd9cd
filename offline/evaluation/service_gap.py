"""`python -m offline.evaluation service-gap`: what the service costs on a plant, against the MPC there.

`offline.evaluation transfer` scores the generated policy alone, with the true plant parameters in its
inputs. The issue's bar for a held-out plant is what the operator gets: the policy behind the service's
safety layer, with mu left to the online estimator. This command runs exactly that
(``plant.safety_eval``'s policy mode: the service over HTTP, the zones posting their telemetry, 3 scenes
on the envelope's diagonal, ``--days`` Tampa-summer days after a 2-hour settle) and, on the same scenes
(same seeds, weather and workload), the MPC planning on that variant's own plant and the tuned PI. Per
plant: the family's objective (per kWh of IT) of each, the gaps, and the service's violation, out-of-band
share and fallback share. Writes ``<out>/service_gap_<family>.csv`` and ``.md``.
"""

from __future__ import annotations

import argparse
import csv
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from offline.evaluation.mpc import MPCController
from offline.evaluation.pid import VectorPI
from offline.evaluation.transfer import pid_gains
from plant.baselines import objective_cost
from plant.core import STEPS_PER_DAY
from plant.safety_eval import SERVICE_GRID, SETTLE_STEPS, Case, case_sim, cases, evaluate
from plant.spec import get_family


def reference_objective(
    case: Case, controller: Any, days: float, settle_steps: int, start_day: int, seed: int = 0
) -> dict[str, float]:
    """``controller`` on the service's scenes of ``case`` (those of ``plant.safety_eval.run_service``):
    the mean objective per kWh of IT, mean violation and out-of-band share after the settle steps."""
    sim = case_sim(case, days + settle_steps / STEPS_PER_DAY, start_day, seed, SERVICE_GRID)
    controller.reset(sim)
    hvac, water, it = (np.zeros(sim.n) for _ in range(3))
    viol, oob, steps = np.zeros(sim.n), np.zeros(sim.n), 0
    for k in range(sim.episode_steps):
        sim.set_actions(np.asarray(controller.act(sim, sim.physical_obs()), dtype=np.float64))
        m = sim.step()
        if k < settle_steps:
            continue
        hvac += m["hvac_energy"]
        water += m["water"]
        it += m["it_energy"]
        viol += m["temperature_violation"] + m["humidity_violation"]
        oob += m["temperature_violation"] > 1e-6
        steps += 1
    cost = objective_cost(get_family(case.family), hvac, water) / np.maximum(it, 1e-9)
    return {
        "objective": float(cost.mean()),
        "mean_violation": float(viol.mean() / max(steps, 1)),
        "out_of_band": float(oob.mean() / max(steps, 1)),
    }


def _log(line: str) -> None:
    print(line, flush=True)


def run_gap(
    family: str,
    variants: Sequence[str] | None,
    models: Path,
    results: Path,
    days: float,
    settle_steps: int = SETTLE_STEPS,
    start_day: int = 180,
    log: Any = _log,
) -> list[dict[str, Any]]:
    base = get_family(family)
    ew, ww = base.objective_weights
    n = len(cases(variants, family))
    log(
        f"[{family}] the service on {n} plant(s), {days:g} days each; then the MPC and the tuned PI per plant"
    )
    served = evaluate(variants, ["policy"], models, days, settle_steps, start_day, None, family=family)
    by_name = {c.name: c for c in cases(variants, family)}
    rows = []
    for r in served:
        case = by_name[r.variant]
        assert r.objective is not None  # a service run measures the energy
        mpc = reference_objective(
            case, MPCController(base, ew=ew, ww=ww, horizon=16, block=16, replan=4, samples=48), days,
            settle_steps, start_day,
        )  # fmt: skip
        pid = reference_objective(
            case, VectorPI(base, pid_gains(family, results)), days, settle_steps, start_day
        )
        row: dict[str, Any] = {
            "family": family,
            "plant": r.variant,
            "heldout": bool(r.heldout),
            "service_objective": r.objective,
            "mpc_objective": mpc["objective"],
            "pid_objective": pid["objective"],
            "gap_mpc": r.objective / mpc["objective"] - 1.0,
            "gap_pid": r.objective / pid["objective"] - 1.0,
            "mean_violation": r.mean_violation,
            "worst_step": r.worst_step,
            "out_of_band": r.out_of_band,
            "fallback_share": r.fallback_share,
            "mpc_violation": mpc["mean_violation"],
            "pid_violation": pid["mean_violation"],
            "pid_out_of_band": pid["out_of_band"],
        }
        rows.append(row)
        log(
            f"[{family}] {row['plant']:<22} service {row['service_objective']:.4f} MPC {row['mpc_objective']:.4f} "
            f"({100 * row['gap_mpc']:+.1f} %) PI {row['pid_objective']:.4f} ({100 * row['gap_pid']:+.1f} %), "
            f"out of band {100 * row['out_of_band']:.1f} %, fallback {100 * row['fallback_share']:.0f} %"
        )
    return rows


def table(rows: Sequence[dict[str, Any]]) -> str:
    head = (
        "| family | plant | held-out | service objective | vs MPC | vs tuned PI | mean viol. C | worst step C "
        "| out of band | fallback | PI mean viol. C / out of band |\n"
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    return head + "".join(
        f"| {r['family']} | {r['plant']} | {'yes' if r['heldout'] else ''} | {r['service_objective']:.4f} "
        f"| {100 * r['gap_mpc']:+.1f} % | {100 * r['gap_pid']:+.1f} % | {r['mean_violation']:.3f} "
        f"| {r['worst_step']:.2f} | {100 * r['out_of_band']:.1f} % | {100 * r['fallback_share']:.0f} % "
        f"| {r['pid_violation']:.3f} / {100 * r['pid_out_of_band']:.1f} % |\n"
        for r in rows
    )


def register(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "service-gap", help="the service (policy + safety net, online mu) against the MPC on each plant"
    )
    p.add_argument("--family", action="append", required=True, help="repeatable")
    p.add_argument(
        "--variant", action="append", help="repeatable; default: the family's nominal scene and variants"
    )
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("--results", type=Path, default=Path("results"), help="evaluation results (tuned PI)")
    p.add_argument("--days", type=float, default=7.0)
    p.add_argument("--out", type=Path, default=Path("results/transfer"))
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    # The service runs report per plant through plant.safety_eval's logger: show them as progress.
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    args.out.mkdir(parents=True, exist_ok=True)
    for f in args.family:
        rows = run_gap(f, args.variant, args.models, args.results, args.days)
        with open(args.out / f"service_gap_{f}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        text = table(rows)
        (args.out / f"service_gap_{f}.md").write_text(text)
        print(text)
    return 0
