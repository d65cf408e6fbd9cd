"""The safe reward compiler: accepted language, refusals with what/where, non-finite outputs, pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from offline.reward.compiler import (
    RewardCompileError,
    RewardRuntimeError,
    _probe_inputs,
    compile_reward,
)
from plant.spec import get_family

GOOD = """band = max(0, abs(zone_air_temperature - temperature_setpoint) - (temperature_band - 0.3))
-10 * band ** 2 - 4 * hvac_power / max(it_power, 1)"""


def _env(n: int = 3, temp: float = 25.0):
    """Probe-shaped inputs (every name the compiler knows) with the values the test needs."""
    env = _probe_inputs(get_family("a"), n, 0)
    for src in ("obs", "metrics"):
        if "zone_air_temperature" in env[src]:
            env[src]["zone_air_temperature"] = np.full(n, temp)
    env["metrics"]["hvac_power"] = np.full(n, 20.0)
    env["metrics"]["it_power"] = np.full(n, 100.0)
    env["psi"]["temperature_setpoint"] = np.full(n, 24.0)
    return env["obs"], env["action"], env["metrics"], env["psi"]


def test_compiles_and_evaluates_vectorised():
    r = compile_reward(GOOD, "a")
    obs, act, met, psi = _env()
    out = r(obs, act, met, psi)
    assert out.shape == (3,)
    # |25 - 24| - (1 - 0.3) = 0.3 -> -10 * 0.09 - 4 * 0.2
    np.testing.assert_allclose(out, -0.9 - 0.8, rtol=1e-6)


def test_pickles_as_source():
    r = compile_reward(GOOD, "a")
    r2 = pickle.loads(pickle.dumps(r))
    np.testing.assert_allclose(r2(*_env()), r(*_env()))


@pytest.mark.parametrize(
    ("source", "what"),
    [
        ("import os\n1", "import"),
        ("zone_air_temperature.real", "attribute"),
        ("__import__('os')", "__import__"),
        ("(lambda x: x)(1)", "lambda"),
        ("sum([x for x in (1, 2)])", "comprehension"),
        ("open('/etc/passwd')", "open"),
        ("nosuchname + 1", "nosuchname"),
        ("'a string'", "string"),
        ("def f():\n    return 1\nf()", "function"),
        ("zone_air_temperature[0]", "subscript"),
    ],
)
def test_refusals_name_what_and_where(source, what):
    with pytest.raises(RewardCompileError) as exc:
        compile_reward(source, "a")
    msg = str(exc.value).lower()
    assert what.lower() in msg
    assert "line" in msg or "top level" in msg


def test_refuses_non_finite_on_probe_inputs():
    with pytest.raises(RewardCompileError, match="finite"):
        compile_reward("1 / (zone_air_temperature - zone_air_temperature)", "a")


def test_runtime_non_finite_raises():
    r = compile_reward("1 / max(zone_air_temperature - 20, 0.001)", "a")
    obs, act, met, psi = _env()
    for d in (obs, met):
        if "zone_air_temperature" in d:
            d["zone_air_temperature"] = np.array([25.0, np.nan, 25.0])
    with pytest.raises(RewardRuntimeError):
        r(obs, act, met, psi)


def test_psi_names_depend_on_family():
    compile_reward("-abs(zone_relative_humidity - humidity_setpoint)", "c")
    with pytest.raises(RewardCompileError, match="humidity_setpoint"):
        compile_reward("-abs(zone_relative_humidity - humidity_setpoint)", "a")


@pytest.mark.parametrize(
    ("source", "what"),
    [
        ("1" + "0" * 400 + "*it_power", "exceeds"),  # was OverflowError (int too large for a float)
        ("1e999*it_power", "exceeds"),  # a float literal that is infinite
        ("-" * 3000 + "zone_air_temperature", "nested too deeply"),  # was RecursionError in the parser
        ("+" * 200 + "it_power", "nested too deeply"),
        ("(" * 300 + "it_power" + ")" * 300, "nested"),
        ("it_power\x00", "null"),
        ("a=1+1+1+1+1+1\n" * 250 + "a*it_power", "too large"),
    ],
)
def test_hostile_sources_raise_only_compile_errors(source, what):
    """Overflowing literals and deep nesting are refusals, never another exception type."""
    with pytest.raises(RewardCompileError, match=what):
        compile_reward(source, "a")


def test_large_but_bounded_literals_still_compile():
    r = compile_reward("-1e9 * hvac_power / max(it_power, 1)", "a", probe=8)
    assert r.names_used == {"hvac_power": "metrics", "it_power": "metrics"}
