"""The BMS failsafe: without an answer the emulator holds the last setpoints until their valid_until, then
runs the local fallback law (the safety net's law, handed over bumplessly), and takes the service's
setpoints again when it answers."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator
from plant.bms.failsafe import Failsafe
from plant.bms.scenario import parse_scenario
from plant.bms.service_process import ServiceProcess
from plant.controllers import FallbackController
from plant.spec import get_family

KEYS = {"operator": "failsafe-operator-key-123", "integrator": "failsafe-integrator-key-123"}
PSI = {"temperature_setpoint": 24.0}


def _obs(**kw: float | None) -> dict[str, float | None]:
    base: dict[str, float | None] = {
        "zone_air_temperature": 25.5, "supply_air_temperature": 17.0, "it_power": 90.0,
        "workload_utilisation": 0.5, "workload_next": 0.5, "outdoor_dry_bulb": 30.0, "outdoor_wet_bulb": 24.0,
        "time_of_day_sin": 0.0, "time_of_day_cos": 1.0,
    }  # fmt: skip
    return {**base, **kw}


def test_hold_until_valid_until_then_the_local_law() -> None:
    fs = Failsafe("a")
    answer = {"supply_air_temperature_setpoint": 16.5, "airflow_fraction": 0.6}
    fs.answered(answer, valid_until=1800.0)
    obs = _obs()
    assert fs.no_answer(900.0, obs, PSI) == (answer, "held")
    setpoints, source = fs.no_answer(1800.0, obs, PSI)  # expired at valid_until
    assert source == "local_fallback"
    # the safety net's law, handed over from the held setpoints (bumpless)
    law = FallbackController("a")
    law.hand_over(np.array([[16.5, 0.6]]))
    vec = np.array([[obs[n] for n in get_family("a").obs_names]], dtype=float)
    expect = law.act_batch(vec, {"temperature_setpoint": np.array([24.0])})[0]
    names = ("supply_air_temperature_setpoint", "airflow_fraction")
    assert [setpoints[n] for n in names] == pytest.approx(expect.tolist())
    assert setpoints != answer and abs(setpoints[names[0]] - 16.5) <= 1.5  # one rate-limited move
    # an answer ends the local law; the next outage holds that answer first
    fs.answered({"supply_air_temperature_setpoint": 18.0, "airflow_fraction": 0.7}, valid_until=3600.0)
    assert fs.no_answer(2700.0, obs, PSI)[1] == "held"
    # a failed zone sensor (null) does not break the law
    out, source = Failsafe("a").no_answer(0.0, _obs(zone_air_temperature=None), PSI)
    assert source == "local_fallback" and all(np.isfinite(v) for v in out.values())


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
    supply = [r["act_supply_air_temperature_setpoint"] for r in rows[8:16]]
    assert all(abs(b - a) <= 1.5 + 1e-9 for a, b in itertools.pairwise(supply))  # bumpless, rate-limited
    assert len(set(supply[1:])) > 1  # the law acts (it does not just hold)
    assert all(r["policy_id"] is None for r in rows[8:16])  # no service answer in the outage
