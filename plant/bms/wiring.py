"""How an emulated BMS writes the service's answer into the plant, in either integration mode.

A **direct** zone's answer carries every action of the family: they are the plant's actions. A
**supervisory** zone's answer carries the family's actions without the airflow fraction (the site's fan
loop keeps the fan) and ``loop_setpoint``, the temperature that loop holds: the loop's setpoint is set on
the plant, and the airflow slot of the plant's action vector, which a supervisory plant ignores, is filled
with the airflow the loop achieved last step (what the BMS read back), so nothing reads an invented value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from plant.core import DCManager

LOOP_SETPOINT = (
    "loop_setpoint"  # the service's name for the site loop's setpoint (service.actions.integration)
)


def integration_of(sim: DCManager) -> str:
    """The zone wiring a BMS on this plant asks the service for: its scene's local-loop mode."""
    return "supervisory" if sim.supervisory else "direct"


def write_setpoints(sim: DCManager, answers: Sequence[Mapping[str, float]]) -> None:
    """Set the plant's actions (and, supervisory, the loops' setpoints) from one answer per zone."""
    names = sim.spec.action_names
    act = np.empty((sim.n, len(names)))
    loop = np.full(sim.n, np.nan)  # NaN: the zone's SLA setpoint (an answer without an active spec)
    for i, sp in enumerate(answers):
        for j, name in enumerate(names):
            act[i, j] = float(sp[name]) if name in sp else float(sim.prev_actions[i, j])
        if LOOP_SETPOINT in sp:
            loop[i] = float(sp[LOOP_SETPOINT])
    if sim.supervisory:
        sim.set_loop_setpoint(loop)
    sim.set_actions(act)
