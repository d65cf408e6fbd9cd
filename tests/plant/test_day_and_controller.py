"""The `plant day` command and the PI controller hold the SLA; the controller responds in the right sense."""

from __future__ import annotations

import pytest

from plant.__main__ import main as plant_main
from plant.controllers import PIController
from plant.day import run_day
from plant.spec import FAMILIES


@pytest.mark.parametrize("family", list(FAMILIES))
def test_pi_day_holds_sla_at_midpoint(family: str) -> None:
    row = run_day(family, seed=1)
    assert row["viol_C"] < 0.05
    assert row["viol_RH"] < 0.5
    # PI tracks setpoint + 0.5 C: the day's mean sits between setpoint and the upper edge
    assert row["setpoint"] < row["mean_T"] < row["setpoint"] + 1.0
    assert 1.05 < row["PUE"] < 1.6 and row["water_L"] > 0


def test_pi_controller_direction_and_bounds() -> None:
    ctrl = PIController.for_family("c")
    psi = {"temperature_setpoint": 24.0, "humidity_setpoint": 55.0}
    hot = ctrl.act({"zone_air_temperature": 27.0, "zone_relative_humidity": 65.0}, psi)
    ctrl.reset()
    cold = ctrl.act({"zone_air_temperature": 22.0, "zone_relative_humidity": 45.0}, psi)
    assert hot["supply_air_temperature_setpoint"] < cold["supply_air_temperature_setpoint"]
    assert hot["dehumidifier_command"] > 0 > cold["dehumidifier_command"]
    ctrl.reset()
    extreme = ctrl.act({"zone_air_temperature": 60.0, "zone_relative_humidity": 100.0}, psi)
    assert extreme["supply_air_temperature_setpoint"] == 12.0 and extreme["dehumidifier_command"] == 1.0


def test_day_command_prints_every_family(capsys: pytest.CaptureFixture[str]) -> None:
    assert plant_main(["day", "--family", "a", "--family", "d", "--days", "0.25"]) == 0
    out = capsys.readouterr().out
    lines = [ln.split() for ln in out.splitlines() if ln.strip().startswith(("a ", "d "))]
    assert [ln[0] for ln in lines] == ["a", "d"]
