"""The previous-action observation contract: manifest entries, the initial rule, load checks."""

from __future__ import annotations

import json

import pytest

from policy_artefact import ArtefactError, load_artefact
from policy_artefact.manifest import Observation
from policy_artefact.previous_action import (
    initial_previous_action,
    previous_action_map,
    previous_observations,
)

ACTIONS = [
    {"name": "supply_air_temperature_setpoint", "unit": "C", "low": 12.0, "high": 28.0, "conservative": 12.0},
    {"name": "airflow_fraction", "unit": "1", "low": 0.3, "high": 1.0, "conservative": 1.0},
]


def test_entries_and_initial_rule():
    obs = previous_observations(ACTIONS)
    assert [o["name"] for o in obs] == [
        "previous_supply_air_temperature_setpoint",
        "previous_airflow_fraction",
    ]
    assert obs[0]["low"] == 12.0 and obs[1]["high"] == 1.0 and obs[0]["unit"] == "C"
    assert previous_action_map([Observation.model_validate(o) for o in obs]) == {
        "previous_supply_air_temperature_setpoint": "supply_air_temperature_setpoint",
        "previous_airflow_fraction": "airflow_fraction",
    }
    assert initial_previous_action(ACTIONS, {"supply_air_temperature": 16.5}) == {
        "supply_air_temperature_setpoint": 16.5,
        "airflow_fraction": 0.65,
    }
    # a reading outside the actuator range is clipped into it; no reading -> mid-range
    assert (
        initial_previous_action(ACTIONS, {"supply_air_temperature": 5.0})["supply_air_temperature_setpoint"]
        == 12.0
    )
    assert initial_previous_action(ACTIONS, {})["supply_air_temperature_setpoint"] == 20.0


def test_artefact_refuses_a_previous_action_of_no_action(tmp_path):
    from artefact_fixtures import make_test_artefact

    from plant.spec import get_family

    art = make_test_artefact(tmp_path / "a", get_family("a").as_dict())
    assert art.previous_actions == {}
    m = json.loads((tmp_path / "a" / "manifest.json").read_text())
    m["observations"][0]["previous_action"] = "fan_speed"
    (tmp_path / "a" / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ArtefactError, match="previous_action='fan_speed' is not one of the actions"):
        load_artefact(tmp_path / "a")
