"""The fallback law's one input mapping (LawInputs.from_readings) and one cold start (cold_start), shared
by the service's safety layer and the plant's FallbackController, and the contract vocabulary's home."""

from __future__ import annotations

import math

import numpy as np
import pytest

import policy_artefact.fallback_law as law
import policy_artefact.roles as roles
from policy_artefact.fallback_law import ActionLayout, FallbackState, LawInputs, cold_start, fallback_step

NAMES = ["supply_air_temperature_setpoint", "airflow_fraction", "dehumidifier_command"]
LAYOUT = ActionLayout.build(NAMES, [12, 0.3, -1], [28, 1, 1], [18, 1, 0])
OBSERVED = ["zone_air_temperature", "supply_air_temperature", "workload_utilisation", "it_power"]


def test_the_vocabulary_lives_in_roles_and_fallback_law_re_exports_it():
    assert law.DEFAULT_ROLES is roles.DEFAULT_ROLES and law.SAFE_SIDE is roles.SAFE_SIDE
    assert law.control_roles({"airflow": "fan"})["airflow"] == "fan"
    with pytest.raises(ValueError, match=r"unknown role\(s\) \['fans'\]"):
        roles.control_roles({"fans": "x"})


def test_from_readings_nan_for_an_observed_reading_missing_none_for_one_not_observed():
    x = LawInputs.from_readings(
        {"zone_air_temperature": 25.0, "it_power": 90.0}, {"temperature_setpoint": 24.0}, OBSERVED
    )
    assert (x.zone_temperature, x.temperature_setpoint, x.it_power) == (25.0, 24.0, 90.0)
    assert math.isnan(x.supply_temperature) and math.isnan(x.utilisation)  # type: ignore[arg-type]
    assert x.zone_humidity is None and x.humidity_setpoint is None  # the family observes no humidity
    x = LawInputs.from_readings({}, {}, OBSERVED)
    assert math.isnan(x.zone_temperature) and math.isnan(x.temperature_setpoint)  # type: ignore[arg-type]
    renamed = dict(roles.DEFAULT_ROLES, zone_temperature="t_zone")
    x = LawInputs.from_readings({"t_zone": 21.0}, {"temperature_setpoint": 22.0}, ["t_zone"], renamed)
    assert x.zone_temperature == 21.0 and x.supply_temperature is None
    cols = {"zone_air_temperature": np.array([25.0, 26.0])}
    x = LawInputs.from_readings(
        cols, {"temperature_setpoint": np.array([24.0, 24.0])}, ["zone_air_temperature"]
    )
    assert x.zone_temperature is cols["zone_air_temperature"]  # arrays pass through (one per scene)


def test_a_humidity_reading_missing_as_nan_or_none_moves_the_law_identically():
    """The service passed a missing humidity reading as None, the plant a NaN column; the one mapping
    gives NaN for a reading the family observes. Both give the same commands, bit for bit."""
    runs = []
    for missing in (None, float("nan")):
        state, out = FallbackState(np.array([18.0, 0.8, 0.2])), []
        for k in range(60):
            rh = missing if k % 4 == 1 else 55.0 + 5.0 * math.sin(k / 5)
            x = LawInputs(24.0 + math.sin(k / 7), 24.0, 18.0, 0.5, 90.0, rh, 50.0)
            a, state = fallback_step(x, state, LAYOUT)
            out.append(a)
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


def test_cold_start_is_the_read_back_else_the_supply_air_and_the_safe_side():
    assert cold_start(LAYOUT).tolist() == [18.0, 1.0, 0.0]
    assert cold_start(LAYOUT, 16.5).tolist() == [16.5, 1.0, 0.0]
    assert cold_start(LAYOUT, 40.0).tolist() == [28.0, 1.0, 0.0]  # clipped to the actuator bounds
    assert cold_start(LAYOUT, 16.5, {1: 0.65, 2: 3.0}).tolist() == [16.5, 0.65, 1.0]
    batch = cold_start(LAYOUT, np.array([16.0, 40.0]), scenes=2)
    assert batch.tolist() == [[16.0, 1.0, 0.0], [28.0, 1.0, 0.0]]
    assert cold_start(LAYOUT, None, scenes=3).shape == (3, 3)
