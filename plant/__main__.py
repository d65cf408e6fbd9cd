"""Command line of the plant.

- `python -m plant day`: one simulated day of every family under the PI controller.
- `python -m plant demo`: the closed-loop demo (starts the service, runs a scenario with DCoPilot and with
  the retraining baseline, prints the phase summary, writes a report folder).
- `python -m plant emulate --url ...`: the BMS emulator against a running service (docker-compose).
"""

from __future__ import annotations

import argparse
import logging
import os
from collections.abc import Sequence
from pathlib import Path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m plant", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    day = sub.add_parser("day", help="one simulated day of every family under the PI controller")
    day.add_argument("--family", action="append", choices=list("abcde"), help="repeatable; default all")
    day.add_argument("--seed", type=int, default=0)
    day.add_argument("--days", type=float, default=1.0)
    demo = sub.add_parser("demo", help="closed-loop demo against a service this command starts and stops")
    _scenario_args(demo)
    demo.add_argument("--report", type=Path, default=Path("reports/demo"), help="report folder (replaced)")
    demo.add_argument("--models", type=Path, default=Path("models"), help="artefact folder for the service")
    demo.add_argument("--no-baseline", action="store_true", help="skip the retraining baseline run")
    demo.add_argument("--database-url", default=None, help="default: SQLite file in the report folder")
    emu = sub.add_parser("emulate", help="run a scenario against a running service")
    _scenario_args(emu)
    emu.add_argument("--url", default=os.environ.get("DCOPILOT_URL", "http://127.0.0.1:8000"))
    emu.add_argument("--operator-key", default=os.environ.get("DCOPILOT_OPERATOR_KEY"))
    emu.add_argument("--integrator-key", default=os.environ.get("DCOPILOT_INTEGRATOR_KEY"))
    emu.add_argument("--report", type=Path, default=None, help="write a report folder here")
    emu.add_argument("--mode", choices=("dcopilot", "retrain"), default="dcopilot")
    emu.add_argument("--wait-s", type=float, default=120.0, help="how long to wait for /readyz")
    emu.add_argument("--repeat", action="store_true", help="run the scenario again and again (compose)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    if args.command == "day":
        from plant.day import main as day_main

        day_main(args.family or list("abcde"), seed=args.seed, days=args.days)
    elif args.command == "demo":
        from plant.bms.demo import run_demo

        run_demo(args.scenario, args.report, args.models, args.retrain_window_days, baseline=not args.no_baseline,
                 step_wall_s=args.step_wall_s, database_url=args.database_url)  # fmt: skip
    elif args.command == "emulate":
        from plant.bms.demo import run_emulator

        return run_emulator(args)
    return 0


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper-40-day", help="shipped scenario name or a YAML path")
    p.add_argument("--retrain-window-days", type=float, default=3.0, help="retraining baseline's window")
    p.add_argument("--step-wall-s", type=float, default=0.0, help="wall seconds per 15-minute step (0: fast)")


if __name__ == "__main__":
    raise SystemExit(main())
