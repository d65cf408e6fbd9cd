"""Command line of the plant.

- `python -m plant day`: one simulated day of every family under the PI controller.
- `python -m plant demo`: the closed-loop demo (starts the service, runs a scenario with DCoPilot and with
  the retraining baseline, prints the phase summary, writes a report folder).
- `python -m plant emulate --url ...`: the BMS emulator against a running service (docker-compose).
- `python -m plant identify --trend-log FILE --points POINTS.yaml --family a`: mu from a BMS trend log.
- `python -m plant trendlog --out FILE`: a 14-day trend log of a (perturbed) scene, for identification tests.
- `python -m plant safety-eval`: the safety net on every plant variant (fallback alone, policy + safety
  layer, adversarial policy + safety layer); see plant/safety_eval/.
- `python -m plant handover`: the fallback law taking over from a policy that ran the zone hot, per variant
  (overshoot through the band, steps until the policy may return); see plant/handover.py.
- `python -m plant variants [--split train|heldout|all]`: the plant variants as a Markdown table.
- `python -m plant onboard`: points to `python -m offline onboard` (a site build is offline's; plant never
  imports offline).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from plant.spec import FAMILIES


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["safety-eval"]:
        from plant.safety_eval import main as safety_main

        return safety_main(argv[1:])
    if argv[:1] == ["onboard"]:
        # onboarding runs a build, and plant must not import offline (offline -> plant): it lives there
        print("onboarding runs a site build, so it is an offline command: python -m offline onboard "
              + " ".join(argv[1:]) + " (docs/onboarding.md)", file=sys.stderr)  # fmt: skip
        return 2
    if argv[:1] == ["handover"]:
        from plant.handover import main as handover_main

        return handover_main(argv[1:])
    parser = argparse.ArgumentParser(prog="python -m plant", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    day = sub.add_parser("day", help="one simulated day of every family under the PI controller")
    day.add_argument("--family", action="append", choices=list(FAMILIES), help="repeatable; default all")
    day.add_argument("--seed", type=int, default=0)
    day.add_argument("--days", type=float, default=1.0)
    demo = sub.add_parser("demo", help="closed-loop demo against a service this command starts and stops")
    _scenario_args(demo)
    demo.add_argument("--report", type=Path, default=Path("reports/demo"), help="report folder (replaced)")
    demo.add_argument("--models", type=Path, default=Path("models"), help="artefact folder for the service")
    demo.add_argument("--no-baseline", action="store_true", help="skip the retraining baseline run")
    demo.add_argument("--database-url", default=None, help="default: SQLite file in the report folder")
    sub.add_parser("safety-eval", help="the safety net on every plant variant (see --help of it)")
    sub.add_parser("handover", help="the fallback law's hand-over from a hot zone, per variant (see --help)")
    emu = sub.add_parser("emulate", help="run a scenario against a running service")
    _scenario_args(emu)
    emu.add_argument("--url", default=os.environ.get("DCOPILOT_URL", "http://127.0.0.1:8000"))
    emu.add_argument("--operator-key", default=os.environ.get("DCOPILOT_OPERATOR_KEY"))
    emu.add_argument("--integrator-key", default=os.environ.get("DCOPILOT_INTEGRATOR_KEY"))
    emu.add_argument("--report", type=Path, default=None, help="write a report folder here")
    emu.add_argument("--mode", choices=("dcopilot", "retrain"), default="dcopilot")
    emu.add_argument("--wait-s", type=float, default=120.0, help="how long to wait for /readyz")
    emu.add_argument("--repeat", action="store_true", help="run the scenario again and again (compose)")
    ident = sub.add_parser("identify", help="identify mu from a BMS trend log; write a calibrated scene")
    ident.add_argument("--trend-log", type=Path, required=True, help="CSV or Parquet export of the BMS")
    ident.add_argument(
        "--points", type=Path, required=True, help="point map YAML (column and unit per point)"
    )
    ident.add_argument("--family", choices=list(FAMILIES), required=True)
    ident.add_argument("--out", type=Path, default=None, help="write the calibrated scene YAML here")
    ident.add_argument("--holdout-days", type=int, default=4, help="last days kept out of the fit")
    ident.add_argument("--bootstrap", type=int, default=16, help="day-bootstrap refits for the spread")
    tlog = sub.add_parser("trendlog", help="write a BMS-style trend log of the plant (PI + PRBS excitation)")
    tlog.add_argument("--out", type=Path, required=True, help="CSV path; POINTS.yaml is written beside it")
    tlog.add_argument("--family", choices=list(FAMILIES), default="a")
    tlog.add_argument("--scene", default=None, help="scene name or YAML path (default: the family's)")
    tlog.add_argument("--variant", default=None, help="a plant variant (plant/scenes/variants) instead")
    tlog.add_argument("--server-units", type=float, default=120.0)
    tlog.add_argument("--days", type=float, default=14.0)
    tlog.add_argument("--seed", type=int, default=0)
    tlog.add_argument("--site-days", type=float, default=0.0, help="first days without the excitation")
    var = sub.add_parser("variants", help="list the plant variants (Markdown table)")
    var.add_argument("--split", choices=("train", "heldout", "all"), default="all")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    if args.command == "variants":
        from plant.variants import variants_table

        print(variants_table(args.split))
    elif args.command == "day":
        from plant.day import main as day_main

        day_main(args.family or list(FAMILIES), seed=args.seed, days=args.days)
    elif args.command == "demo":
        from plant.bms.demo import run_demo

        run_demo(args.scenario, args.report, args.models, args.retrain_window_days, baseline=not args.no_baseline,
                 step_wall_s=args.step_wall_s, database_url=args.database_url)  # fmt: skip
    elif args.command == "emulate":
        from plant.bms.demo import run_emulator

        return run_emulator(args)
    elif args.command == "identify":
        from plant.identify.cli import run_identify

        return run_identify(args.trend_log, args.points, args.family, args.out, args.holdout_days,
                            args.bootstrap)  # fmt: skip
    elif args.command == "trendlog":
        from plant.identify.cli import run_trendlog

        return run_trendlog(args.out, args.family, args.scene, args.server_units, args.days, args.seed,
                            variant=args.variant, site_days=args.site_days)  # fmt: skip
    return 0


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper-40-day", help="shipped scenario name or a YAML path")
    p.add_argument("--retrain-window-days", type=float, default=3.0, help="retraining baseline's window")
    p.add_argument("--step-wall-s", type=float, default=0.0, help="wall seconds per 15-minute step (0: fast)")


if __name__ == "__main__":
    raise SystemExit(main())
