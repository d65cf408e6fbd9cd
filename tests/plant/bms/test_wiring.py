"""The emulated BMS writes a supervisory answer as a site would: the loop's setpoint on the plant, the
airflow left to the loop (its slot filled with the read-back, never an invented value); a direct answer
is the plant's actions; the failsafe hands a supervisory zone's held answer over without an airflow."""

from __future__ import annotations

import numpy as np
import pytest

from plant.bms.failsafe import Failsafe
from plant.bms.wiring import integration_of, write_setpoints
from plant.core import DCManager

LIGHT_SUP = "z1-light-contained-steps-supervisory"


def _sim(variant: str | None) -> DCManager:
    sim = DCManager("a", [120.0], [24.0], days=1, start_day=180, variant=variant)
    sim.reset_one(0, np.random.default_rng(0))
    return sim


def test_a_supervisory_answer_sets_the_loop_and_leaves_the_fan_to_it() -> None:
    sim = _sim(LIGHT_SUP)
    assert integration_of(sim) == "supervisory"
    for _ in range(40):
        before = sim.prev_actions[0, 1]  # the airflow the loop achieved last step (the BMS's read-back)
        write_setpoints(sim, [{"supply_air_temperature_setpoint": 20.0, "loop_setpoint": 23.5}])
        assert sim.applied_actions[0].tolist() == [20.0, before]
        m = sim.step()
    assert sim.loop_setpoint[0] == 23.5
    assert m["zone_air_temperature"][0] == pytest.approx(23.5, abs=0.1)  # the loop holds what it was told
    write_setpoints(
        sim, [{"supply_air_temperature_setpoint": 20.0}]
    )  # no spec: the loop's own (SLA) setpoint
    assert np.isnan(sim.loop_setpoint[0])


def test_a_direct_answer_is_the_plants_actions() -> None:
    sim = _sim(None)
    assert integration_of(sim) == "direct"
    write_setpoints(sim, [{"supply_air_temperature_setpoint": 18.5, "airflow_fraction": 0.7}])
    assert sim.applied_actions[0].tolist() == [18.5, 0.7]


def test_the_failsafe_hands_a_supervisory_answer_over_to_the_local_law() -> None:
    fs = Failsafe("a")
    fs.answered({"supply_air_temperature_setpoint": 19.0, "loop_setpoint": 24.0}, valid_until=100.0)
    obs = {"zone_air_temperature": 24.5, "supply_air_temperature": 19.0, "previous_airflow_fraction": 0.62}
    held, source = fs.no_answer(50.0, obs, {"temperature_setpoint": 24.0})
    assert source == "held" and held["loop_setpoint"] == 24.0
    out, source = fs.no_answer(200.0, obs, {"temperature_setpoint": 24.0})  # expired: the local law
    assert source == "local_fallback" and set(out) == {"supply_air_temperature_setpoint", "airflow_fraction"}
