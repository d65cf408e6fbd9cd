"""The contract's control vocabulary: which family variable plays which role for the fallback law and the
safety layer (:data:`DEFAULT_ROLES`, renamed per artefact by a manifest's ``control_roles``), and the
actuators' safe-side values (:data:`SAFE_SIDE`). Written once here; the law, the service's safety layer,
the plant's fallback controller and the offline manifest writer read it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

# control role -> the family's variable name. A manifest may rename any of them in an optional
# ``control_roles`` object (see :func:`control_roles`); nothing else hard-codes them.
DEFAULT_ROLES: dict[str, str] = {
    "zone_temperature": "zone_air_temperature",  # observation, C
    "supply_temperature": "supply_air_temperature",  # observation, C (optional)
    "utilisation": "workload_utilisation",  # observation, 1 (optional, load feedforward)
    "it_power": "it_power",  # observation, kW (optional: fits the load model of the feedforward)
    "zone_humidity": "zone_relative_humidity",  # observation, %RH (optional)
    "supply_setpoint": "supply_air_temperature_setpoint",  # action, C
    "airflow": "airflow_fraction",  # action, 1 (optional)
    "humidity_unit": "dehumidifier_command",  # action, >0 dehumidify (optional)
    # action, C (optional): the water the cooling coil is fed with, what limits its reach; the envelope's
    # lever when the coil cannot reach its supply setpoint (absent: every other actuator is)
    "coil_water_setpoint": "chilled_water_setpoint",
    "temperature_setpoint": "temperature_setpoint",  # psi, C
    "humidity_setpoint": "humidity_setpoint",  # psi, %RH (optional)
    "temperature_band": "temperature_band",  # sla, C
    "humidity_band": "humidity_band",  # sla, %RH (optional)
}


# Safe-side actuator values (maximum cooling, humidity unit off): what the offline writer puts in a
# manifest's ``conservative`` field and where the plant's fallback ramps the actuators it does not regulate.
SAFE_SIDE: dict[str, float] = {
    "supply_air_temperature_setpoint": 18.0,
    "airflow_fraction": 1.0,
    "dehumidifier_command": 0.0,
    "chilled_water_setpoint": 7.0,
    "tower_fan_speed": 1.0,
}


def control_roles(renamed: Mapping[str, Any] | None) -> dict[str, str]:
    """Role -> name: :data:`DEFAULT_ROLES` overridden by ``renamed`` (a manifest's ``control_roles``);
    an unknown role is an error naming the known ones."""
    roles = dict(DEFAULT_ROLES)
    extra = renamed or {}
    unknown = sorted(set(extra) - set(DEFAULT_ROLES))
    if unknown:
        raise ValueError(f"manifest control_roles has unknown role(s) {unknown}; roles are {sorted(roles)}")
    roles.update({str(k): str(v) for k, v in extra.items()})
    return roles
