"""`python -m plant safety-eval`: the safety net measured on every plant variant, held-out ones included.

Three modes, each on a batch of scenes per variant (server units x SLA setpoint corners and middle),
Tampa summer weather from `--start-day`, `--days` measured days after a 2-hour settle (kept from when the
simulator started from a synthetic supply-air reading 10 K below the zone, so the figures stay comparable;
`--settle-steps 0` measures from the first step):

- `fallback`: the fallback law alone (`plant.controllers.FallbackController`, the service's own law);
- `policy`: the committed generated policy behind the service's safety layer, over HTTP (a service this
  command starts, as the demo does);
- `adversarial`: the same service with a policy that always asks for the warmest supply air at the lowest
  airflow (an artefact written here whose main policy is constant), so the safety net alone must hold.

Per variant and mode: mean violation, worst step, the share of steps out of band, the largest 2-hour peak-to-peak swing of the zone
temperature after the first measured day (:func:`swing`), and the fallback share. The bars of issue 10 are
checked and printed beside the table; a PNG plots worst step and swing per variant. `--family c` runs the
zone-2 plants on family c (temperature and humidity SLA; each scene's humidity setpoint one of 50/55/60
%RH, every temperature setpoint with each) and adds the same three figures for relative humidity (%RH).
"""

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

    p = argparse.ArgumentParser(prog="python -m plant safety-eval", description=__doc__)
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
