"""`python -m plant safety-eval`: the safety net measured on every plant variant, held-out ones included
(the command and its modes: :mod:`plant.safety_eval.cli`).

By concern: cases (the plants and their scenes), running (the three modes), rows (the typed Row, its
measures and the bars), tables, figure, margins (--margins: the law's loop margins) and cli.
"""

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
