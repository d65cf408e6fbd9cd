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
    """One identified plant parameter with its unit, physical range and the tolerance of its estimate.

    `tolerance`: an online estimate whose standard error is within it is ``ok``, beyond it ``uncertain``,
    beyond `UNIDENTIFIED` of it not identifiable (service.telemetry.plant_context_estimate); relative to the
    estimate, or in `unit` when `absolute` (a quantity whose truth may be 0, where a relative error has no
    scale; such a quantity may also be estimated at or below 0)."""

    name: str
    unit: str
    low: float
    high: float
    tolerance: float
    absolute: bool
    description: str = ""


# Moist-air specific heat of the supply air in the coil heat balance (kJ/(kg K)); the plant's own value
# varies with humidity ratio (1.006 + 1.86 W), W ~ 0.01 in a cooled room.
CP_SUPPLY_AIR = 1.025
# C: the server inlet at which mu's IT design load, idle floor and slope are stated: within reach of every
# SLA band (setpoints 22-27 C +-1) and clear of the leakage / fan thresholds real servers and the variants
# have (20-24 C), where a slope "at" the threshold would be ill-defined
INLET_REFERENCE_C = 25.0
# kW of CRAC fan heat per kg/s of design airflow at full speed, which the online room heat balance assumes
# where the samples carry no fan power (Settings.crac_specific_fan_heat defaults to it): EC plug fans of a
# CRAH at design static pressure draw ~0.4-0.8 kW per kg/s (belt-driven CRAC fans up to ~1); the product's
# scenes have 0.6 (15 kW at 25 kg/s). Set to 0.3 on those scenes (half) it moved a day's m_design by 1-2 %:
# at the airflows a cooled room runs (f ~ 0.5-0.8) the fan heat is a few % of the coil's (up to ~10 % at
# f = 0.8 with light servers).
SPECIFIC_FAN_HEAT = 0.6
SPECIFIC_FAN_HEAT_SPREAD = 0.2  # its one-sigma uncertainty (0.4-0.8), propagated into m_design's error
# an online estimate is not identifiable when its standard error exceeds this many tolerances (a number
# would mislead)
UNIDENTIFIED = 5.0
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


# tolerances: 5 % of D, 10 % of m/D, 20 % of C, 0.5 %/K of slope, 0.05 of idle fraction
MU_PARAMETERS: tuple[MuParameter, ...] = (
    MuParameter(
        "it_design_load", "kW", 20.0, 2000.0, 0.05, False,
        "IT power at full utilisation (server_units x peak kW)",
    ),
    MuParameter(
        "airflow_per_it_kw", "kg/s/kW", 0.05, 0.6, 0.1, False,
        "cooling-unit design airflow per kW of IT design load",
    ),
    MuParameter(
        "thermal_capacity", "MJ/K", 5.0, 2000.0, 0.2, False, "room air + equipment/structure heat capacity"
    ),
    MuParameter(
        "inlet_sensitivity", "%/K", 0.0, 15.0, 0.5, True, "IT power rise per K of server inlet temperature"
    ),
    MuParameter("idle_fraction", "1", 0.0, 0.95, 0.05, True, "server idle power as a fraction of peak"),
)  # fmt: skip
MU_NAMES = tuple(v.name for v in MU_PARAMETERS)
MU_BY_NAME = {v.name: v for v in MU_PARAMETERS}
