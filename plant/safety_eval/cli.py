"""``python -m plant safety-eval``: arguments, the run, the table and the exit status."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from plant.safety_eval.cases import SETTLE_STEPS, cases
from plant.safety_eval.margins import margins_table
from plant.safety_eval.rows import MODES, passes
from plant.safety_eval.running import evaluate
from plant.safety_eval.tables import table


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    import plant.safety_eval

    p = argparse.ArgumentParser(prog="python -m plant safety-eval", description=plant.safety_eval.__doc__)
    p.add_argument("--variant", action="append", help="repeatable; default: nominal scenes and every variant")
    p.add_argument("--mode", action="append", choices=MODES, help="repeatable; default all three")
    p.add_argument("--days", type=float, default=7.0, help="measured days (after the settle days)")
    p.add_argument("--settle-steps", type=int, default=SETTLE_STEPS, help="left out at the start")
    p.add_argument("--start-day", type=int, default=180, help="day of the year (180: Tampa, late June)")
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument(
        "--family",
        help="run the plants of this family on it (e.g. c: zone 2 with the humidity SLA, %%RH columns)",
    )
    p.add_argument("--out", type=Path, default=Path("reports/safety"), help="JSON + PNG folder")
    p.add_argument(
        "--margins", action="store_true", help="only the loop margins per variant (measured plant)"
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    if args.margins:
        print(margins_table(cases(args.variant, args.family)))
        return 0
    rows = evaluate(args.variant, args.mode or list(MODES), args.models, args.days, args.settle_steps, args.start_day,
                    args.out, args.family)  # fmt: skip
    print(table(rows))
    print(f"(plot: {args.out / 'safety_eval.png'})")
    return 0 if all(passes(r) for r in rows) else 1
