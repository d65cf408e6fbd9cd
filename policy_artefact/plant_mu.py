"""mu as the identified plant: the one table of its parameters (names, units, physical ranges).

Both sides read it: ``plant.identify`` (offline identification from a BMS trend log, ``mu_of_scene`` for a
scene's truth) and the service's online estimator (``service.telemetry``), which may import this contract
package but never ``plant``. FORMAT.md ("Identified plant parameters") and docs/plant.md ("mu: identifiable
plant parameters") give the reasons for each parameter.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MuParameter:
    """One identified plant parameter with its unit and physical range."""

    name: str
    unit: str
    low: float
    high: float
    description: str = ""


# Moist-air specific heat of the supply air in the coil heat balance (kJ/(kg K)); the plant's own value
# varies with humidity ratio (1.006 + 1.86 W), W ~ 0.01 in a cooled room.
CP_SUPPLY_AIR = 1.025
# C: the server inlet at which mu's IT design load, idle floor and slope are stated: within reach of every
# SLA band (setpoints 22-27 C +-1) and clear of the leakage / fan thresholds real servers and the variants
# have (20-24 C), where a slope "at" the threshold would be ill-defined
INLET_REFERENCE_C = 25.0
# an inlet slope is a statement about INLET_REFERENCE_C only when the data came this near it: server fans and
# leakage ramp from a knee (ASHRAE-class servers: 24-27 C inlet), and a knee above every temperature seen is
# not in the data (the online estimate and `plant identify` both say so)
SLOPE_REACH_K = 1.0


def knee_unseen(warmest_c: float | None, whose: str) -> str:
    """Why an inlet slope says nothing about `INLET_REFERENCE_C` when the data's warmest zone air
    `warmest_c` stayed `SLOPE_REACH_K` below it ("" when it came near enough or is unknown); `whose` names
    the data ("the window's", "the training days'")."""
    if warmest_c is None or warmest_c >= INLET_REFERENCE_C - SLOPE_REACH_K:
        return ""
    return (
        f"{whose} warmest zone air was {warmest_c:.1f} C: a fan or leakage knee between it and "
        f"{INLET_REFERENCE_C:g} C is not in the data"
    )


MU_PARAMETERS: tuple[MuParameter, ...] = (
    MuParameter(
        "it_design_load", "kW", 20.0, 2000.0, "IT power at full utilisation (server_units x peak kW)"
    ),
    MuParameter(
        "airflow_per_it_kw", "kg/s/kW", 0.05, 0.6, "cooling-unit design airflow per kW of IT design load"
    ),
    MuParameter("thermal_capacity", "MJ/K", 5.0, 2000.0, "room air + equipment/structure heat capacity"),
    MuParameter("inlet_sensitivity", "%/K", 0.0, 15.0, "IT power rise per K of server inlet temperature"),
    MuParameter("idle_fraction", "1", 0.0, 0.95, "server idle power as a fraction of peak"),
)
MU_NAMES = tuple(v.name for v in MU_PARAMETERS)
MU_BY_NAME = {v.name: v for v in MU_PARAMETERS}
