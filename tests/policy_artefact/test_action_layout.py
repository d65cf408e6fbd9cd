"""Where the control roles sit in an action vector: the coil's water setpoint is found by its role, is one
of the actuators the fallback law ramps, and is absent (None) where the family has none or a manifest
renames it to a variable that is not an action."""

from __future__ import annotations

import pytest

from policy_artefact.fallback_law import DEFAULT_ROLES, ActionLayout, control_roles

D_ACTIONS = [
    "supply_air_temperature_setpoint",
    "airflow_fraction",
    "chilled_water_setpoint",
    "tower_fan_speed",
]
D_LOW, D_HIGH, D_SAFE = [12, 0.3, 6, 0.2], [28, 1, 18, 1], [18, 1, 7, 1]


def test_the_coil_water_setpoint_is_found_by_its_role_among_the_others() -> None:
    lay = ActionLayout.build(D_ACTIONS, D_LOW, D_HIGH, D_SAFE)
    assert (lay.supply, lay.airflow, lay.humidity_unit) == (0, 1, None)
    assert lay.others == (2, 3)
    assert lay.coil_water == 2


def test_no_coil_water_setpoint_without_the_action_or_with_a_renamed_role() -> None:
    a = ActionLayout.build(D_ACTIONS[:2], D_LOW[:2], D_HIGH[:2], D_SAFE[:2])
    assert a.others == () and a.coil_water is None
    roles = control_roles({"coil_water_setpoint": "condenser_water_setpoint"})
    b = ActionLayout.build(D_ACTIONS, D_LOW, D_HIGH, D_SAFE, roles)
    assert b.others == (2, 3) and b.coil_water is None
    # a manifest naming a variable of its own for the role
    names = ["supply_air_temperature_setpoint", "tower_fan_speed", "chw_sp"]
    roles = control_roles({"coil_water_setpoint": "chw_sp"})
    c = ActionLayout.build(names, [12, 0.2, 6], [28, 1, 18], [18, 1, 7], roles)
    assert c.coil_water == 2


def test_unknown_roles_are_refused_by_name() -> None:
    assert "coil_water_setpoint" in DEFAULT_ROLES
    with pytest.raises(ValueError, match="coil_water"):
        control_roles({"coil_water": "chilled_water_setpoint"})
