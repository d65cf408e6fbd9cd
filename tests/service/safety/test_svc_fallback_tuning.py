"""The service's fallback law runs the emulator's constants: one FallbackTuning
(policy_artefact.fallback_law, which plant.controllers.FallbackController uses) gives the settings' defaults,
Settings.fallback_tuning builds the law's tuning from the settings, and a setting (or its DCOPILOT_ env var)
reaches the law."""

from __future__ import annotations

from dataclasses import fields

import pytest

from policy_artefact.fallback_law import FallbackTuning
from service.actions.safety import SafetyLayer
from service.settings import FALLBACK_TUNABLE, Settings

# the env var names are the deployment's interface: they do not move with the refactor
ENV = {
    "gain": "DCOPILOT_FALLBACK_GAIN",
    "damping": "DCOPILOT_FALLBACK_DAMPING",
    "max_supply_step_c": "DCOPILOT_FALLBACK_MAX_SUPPLY_STEP_C",
    "target_offset_c": "DCOPILOT_FALLBACK_TARGET_OFFSET_C",
    "cooling_fade_start_c": "DCOPILOT_FALLBACK_COOLING_FADE_START_C",
    "airflow_floor": "DCOPILOT_FALLBACK_AIRFLOW_FLOOR",
    "humidity_gain": "DCOPILOT_FALLBACK_HUMIDITY_GAIN",
    "humidity_damping": "DCOPILOT_FALLBACK_HUMIDITY_DAMPING",
    "humidity_target_offset_rh": "DCOPILOT_FALLBACK_HUMIDITY_TARGET_OFFSET_RH",
}


def test_service_defaults_are_the_laws_defaults_humidity_terms_included():
    layer = SafetyLayer(Settings(auth_disabled=True))
    assert layer.tuning == FallbackTuning() == Settings(auth_disabled=True).fallback_tuning
    assert set(FALLBACK_TUNABLE) == set(ENV)
    assert {f.name for f in fields(FallbackTuning) if f.name.startswith("humidity")} <= set(FALLBACK_TUNABLE)
    for name in FALLBACK_TUNABLE:
        assert Settings.model_fields[f"fallback_{name}"].default == getattr(FallbackTuning(), name), name
    # the documented defaults of the env vars (docs/service.md), unchanged now that the settings read them
    # from FallbackTuning instead of a copy
    assert {n: Settings.model_fields[f"fallback_{n}"].default for n in FALLBACK_TUNABLE} == {
        "gain": 0.4,
        "damping": 0.25,
        "max_supply_step_c": 1.5,
        "target_offset_c": -0.3,  # issue 24: 0.3 C above the setpoint, the airflow regulated (docs/plant.md)
        "cooling_fade_start_c": 0.45,  # where it was (0.75 C above the setpoint) when the target moved
        "airflow_floor": 0.5,
        "humidity_gain": 0.015,
        "humidity_damping": 0.02,
        "humidity_target_offset_rh": 0.0,
    }


@pytest.mark.parametrize("name", sorted(ENV))
def test_each_env_var_reaches_the_law(monkeypatch, name):
    value = getattr(FallbackTuning(), name) / 2 + 0.01
    monkeypatch.setenv(ENV[name], str(value))
    t = SafetyLayer(Settings(auth_disabled=True)).tuning
    assert getattr(t, name) == pytest.approx(value)
    others = {f.name for f in fields(FallbackTuning)} - {name}
    assert all(getattr(t, o) == getattr(FallbackTuning(), o) for o in others)


def test_humidity_settings_reach_the_law():
    s = Settings(
        auth_disabled=True,
        fallback_humidity_gain=0.02,
        fallback_humidity_damping=0.0,
        fallback_humidity_target_offset_rh=1.0,
    )
    t = SafetyLayer(s).tuning
    assert (t.humidity_gain, t.humidity_damping, t.humidity_target_offset_rh) == (0.02, 0.0, 1.0)


def test_cooling_fade_setting_reaches_the_law():
    t = SafetyLayer(Settings(auth_disabled=True, fallback_cooling_fade_start_c=0.0)).tuning
    assert t.cooling_fade_start_c == 0.0 and t.cooling_fade_width_c == FallbackTuning().cooling_fade_width_c
