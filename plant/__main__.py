"""Command line of the plant: `python -m plant day` (a simulated day of every family)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m plant", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    day = sub.add_parser("day", help="one simulated day of every family under the PI controller")
    day.add_argument("--family", action="append", choices=list("abcde"), help="repeatable; default all")
    day.add_argument("--seed", type=int, default=0)
    day.add_argument("--days", type=float, default=1.0)
    args = parser.parse_args(argv)
    if args.command == "day":
        from plant.day import main as day_main

        day_main(args.family or list("abcde"), seed=args.seed, days=args.days)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
