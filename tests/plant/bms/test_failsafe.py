"""The BMS failsafe: without an answer the emulator holds the last setpoints until their valid_until, then
runs the local fallback law, and takes the service's setpoints again when it answers."""

from __future__ import annotations

from pathlib import Path

import pytest

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator
from plant.bms.failsafe import Failsafe
from plant.bms.scenario import parse_scenario
from plant.bms.service_process import ServiceProcess
from plant.controllers import PIController

KEYS = {"operator": "failsafe-operator-key-123", "integrator": "failsafe-integrator-key-123"}
PSI = {"temperature_setpoint": 24.0}


def test_hold_until_valid_until_then_the_local_law() -> None:
    fs = Failsafe("a")
    answer = {"supply_air_temperature_setpoint": 16.5, "airflow_fraction": 0.6}
    fs.answered(answer, valid_until=1800.0)
    obs = {"zone_air_temperature": 25.5, "supply_air_temperature": 17.0}
    assert fs.no_answer(900.0, obs, PSI) == (answer, "held")
    setpoints, source = fs.no_answer(1800.0, obs, PSI)  # expired at valid_until
    assert source == "local_fallback"
    assert setpoints == PIController.for_family("a").act(obs, PSI)
    assert setpoints != answer  # the local law, not the stale answer
    # a failed zone sensor: the loop runs open at its nominal point
    nominal, _ = Failsafe("a").no_answer(0.0, {"zone_air_temperature": None}, PSI)
    assert nominal == PIController.for_family("a").act({"zone_air_temperature": 24.0}, PSI)


@pytest.mark.slow
def test_emulator_rides_a_network_outage_on_its_failsafe(tmp_path: Path, demo_models: Path) -> None:
    sc = parse_scenario({
        "name": "outage", "days": 0.25, "seed": 1, "start_day": 180,
        "zones": [{"id": "z1", "family": "a", "mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24.0}}],
        "events": [{"day": 8 / 96, "type": "network_outage", "hours": 2}],
    })  # fmt: skip
    env = {
        "DCOPILOT_DATABASE_URL": f"sqlite:///{tmp_path / 'dcopilot.db'}",
        "DCOPILOT_MODELS_DIR": str(demo_models),
        "DCOPILOT_API_KEYS": ",".join(f"{r}:{r}:{k}" for r, k in KEYS.items()),
        "DCOPILOT_ACCESS_LOG": "false",
        "DCOPILOT_STALENESS_CLOCK": "zone",
        "DCOPILOT_SETPOINT_VALIDITY_S": "1800",
    }
    with ServiceProcess(env, tmp_path / "service.log") as svc:
        client = ServiceClient(svc.url, KEYS["operator"], KEYS["integrator"])
        rows = Emulator(sc, client).run().rows
        client.close()
    sources = [r["setpoint_source"] for r in rows]
    # last answer at step 7, valid for 30 min: step 8 holds it, steps 9..15 run the local law
    assert sources == ["service"] * 8 + ["held"] + ["local_fallback"] * 7 + ["service"] * 8
    act = [k for k in rows[0] if k.startswith("act_")]
    assert [rows[8][k] for k in act] == [rows[7][k] for k in act]
    law = PIController.for_family("a")
    for r in rows[9:16]:  # the PI law on the emulator's own reading
        expect = law.act({"zone_air_temperature": r["obs_zone_air_temperature"]}, PSI)
        assert r["act_supply_air_temperature_setpoint"] == pytest.approx(
            expect["supply_air_temperature_setpoint"]
        )
    assert all(r["policy_id"] is None for r in rows[8:16])  # no service answer in the outage
