"""Previous-action observations: the setpoints a zone ran under during the last control step.

A policy that sees only the plant's readings can act as a proportional controller at best: on a plant
whose gain differs from the training plant's (less airflow per kW, no idle floor) it settles off the band.
Given the setpoints in force during the last step, it can act in velocity form (new = previous + a
correction from the zone error), which removes that offset, the way the fallback PI's integral does.

An artefact declares such an observation in its manifest's ``observations`` list as
``{"name": "previous_<action>", "unit", "low", "high", "previous_action": "<action>"}`` (bounds and unit
of that action). Who fills it in:

- offline (training, rollouts, evaluation): the plant's applied setpoints of the last step;
- the service: the client's value when it sends one (a BMS reading back the active setpoint), else the
  setpoints the service last served that zone (policy or fallback).

With no last step (episode start, a zone's first request, a restart), both use `initial_previous_action`:
the supply-air setpoint is taken as the measured supply-air temperature (what the coil delivers), every
other action sits at the middle of its range. Defined once here so that training and serving agree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from policy_artefact.manifest import Observation

PREFIX = "previous_"
SUPPLY_SETPOINT, SUPPLY_READING = "supply_air_temperature_setpoint", "supply_air_temperature"


def previous_name(action: str) -> str:
    """The observation name of action `action`'s previous value."""
    return PREFIX + action


def previous_observations(actions: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Manifest observation entries for the previous values of `actions` (manifest action entries)."""
    return [
        {
            "name": previous_name(str(a["name"])),
            "unit": a["unit"],
            "low": float(a["low"]),
            "high": float(a["high"]),
            "previous_action": str(a["name"]),
            "description": f"{a['name']} in force during the last control step",
        }
        for a in actions
    ]


def previous_action_map(observations: Sequence[Observation]) -> dict[str, str]:
    """observation name -> action name, for the manifest observations that are previous actions."""
    return {o.name: o.previous_action for o in observations if o.previous_action}


def initial_previous_action(
    actions: Sequence[Mapping[str, Any]], readings: Mapping[str, float | None]
) -> dict[str, float]:
    """action name -> the value assumed for it when no last step is known (see the module docstring)."""
    out: dict[str, float] = {}
    for a in actions:
        name, lo, hi = str(a["name"]), float(a["low"]), float(a["high"])
        value = 0.5 * (lo + hi)
        if name == SUPPLY_SETPOINT and readings.get(SUPPLY_READING) is not None:
            value = float(readings[SUPPLY_READING])  # type: ignore[arg-type]
        out[name] = min(hi, max(lo, value))
    return out
