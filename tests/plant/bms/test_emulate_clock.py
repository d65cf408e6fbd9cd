"""`python -m plant emulate` against a service on the default staleness clock: the accelerated clock makes
every current reading `stale`, and the summary must say so with the fix; on the zone clock it must not
(a `stale` gateway fault is the scenario's, not the clock's)."""

from __future__ import annotations

import argparse
import logging
import re
from pathlib import Path

import pytest
import yaml

from plant.bms.demo import run_emulator
from plant.bms.service_process import ServiceProcess, emulator_env

pytestmark = pytest.mark.slow

SCENARIO = {
    "name": "clock", "days": 0.125, "seed": 1, "start_day": 180,
    "zones": [{"id": "z1", "family": "a", "mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24.0}}],
    "events": [{"day": 4 / 96, "type": "sensor_fault", "zone": "z1", "mode": "stale", "hours": 1},
               {"day": 9 / 96, "type": "sla_change", "zone": "z1", "psi": {"temperature_setpoint": 23.5}}],
}  # fmt: skip
STEPS = 12


def _emulate(tmp_path: Path, models: Path, clock: str, capsys: pytest.CaptureFixture[str]) -> str:
    scenario = tmp_path / f"{clock}.yaml"
    scenario.write_text(yaml.safe_dump(SCENARIO))
    env, keys = emulator_env(f"sqlite:///{tmp_path / f'{clock}.db'}", models, "clock")
    if clock == "server":
        del env["DCOPILOT_STALENESS_CLOCK"]  # the service's default, as somebody else runs it
    with ServiceProcess(env, tmp_path / f"{clock}.log") as svc:
        args = argparse.Namespace(url=svc.url, operator_key=keys["operator"], integrator_key=keys["integrator"],
                                  wait_s=30.0, scenario=str(scenario), mode="dcopilot", retrain_window_days=3.0,
                                  step_wall_s=0.0, report=None, repeat=False)  # fmt: skip
        capsys.readouterr()
        assert run_emulator(args) == 0
    return capsys.readouterr().out


def test_the_summary_warns_when_the_service_judges_the_fast_clock_stale(
    tmp_path: Path, demo_models: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = _emulate(tmp_path, demo_models, "server", capsys)
    # the 4 steps of the stale fault are the scenario's own: 8 of 12 are the clock's
    assert f"WARNING: the service served {STEPS - 4} of {STEPS} steps from its fallback as `stale`" in out
    assert "start the service with DCOPILOT_STALENESS_CLOCK=zone" in out


def test_no_warning_on_the_zone_clock(
    tmp_path: Path, demo_models: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="plant.bms")
    out = _emulate(tmp_path, demo_models, "zone", capsys)
    assert "WARNING" not in out and "hall" not in out and "z1" in out  # the phase table was printed
    assert "calls a current reading stale" not in caplog.text
    # the spec post's generation time reads in ms with two decimals (was '721.1719999986599 us')
    (line,) = [r.getMessage() for r in caplog.records if "spec posted" in r.getMessage()]
    assert re.search(r"generated in \d+\.\d\d ms,", line), line
