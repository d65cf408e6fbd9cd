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

# (the docstring above is the command's --help.) The package, by concern: cases (the plants and their
# scenes), running (the three modes), rows (the typed Row, its measures and the bars), tables, figure,
# margins (--margins: the law's loop margins) and cli.

from plant.safety_eval.cases import (
    EPOCH,
    GRID,
    HUMIDITY_SETPOINTS,
    SERVERS,
    SERVICE_GRID,
    SETPOINTS,
    SETTLE_STEPS,
    Case,
    case_sim,
    cases,
    humidity_setpoint,
)
from plant.safety_eval.cli import main
from plant.safety_eval.figure import plot
from plant.safety_eval.margins import loop_margins, margins_table, step_response
from plant.safety_eval.rows import (
    BARS,
    MODES,
    OUT_OF_BAND_C,
    SWING_WINDOW_STEPS,
    Bar,
    HumidityFigures,
    Row,
    passes,
    stats,
    swing,
)
from plant.safety_eval.running import _service_runs, adversarial_artefact, evaluate, run_fallback, run_service
from plant.safety_eval.tables import summary, table

__all__ = [
    "BARS",
    "EPOCH",
    "GRID",
    "HUMIDITY_SETPOINTS",
    "MODES",
    "OUT_OF_BAND_C",
    "SERVERS",
    "SERVICE_GRID",
    "SETPOINTS",
    "SETTLE_STEPS",
    "SWING_WINDOW_STEPS",
    "Bar",
    "Case",
    "HumidityFigures",
    "Row",
    "_service_runs",
    "adversarial_artefact",
    "case_sim",
    "cases",
    "evaluate",
    "humidity_setpoint",
    "loop_margins",
    "main",
    "margins_table",
    "passes",
    "plot",
    "run_fallback",
    "run_service",
    "stats",
    "step_response",
    "summary",
    "swing",
    "table",
]
