"""The service's fallback law runs the emulator's constants: the settings' defaults are the law's defaults
(policy_artefact.fallback_law.FallbackTuning, which plant.controllers.FallbackController uses), and a setting
reaches the law."""

from __future__ import annotations

from dataclasses import fields

from policy_artefact.fallback_law import FallbackTuning
from service.actions.safety import SafetyLayer
from service.settings import Settings

EXPOSED = {
    "gain": "fallback_gain",
    "damping": "fallback_damping",
    "max_supply_step_c": "fallback_max_supply_step_c",
    "target_offset_c": "fallback_target_offset_c",
    "cooling_fade_start_c": "fallback_cooling_fade_start_c",
    "humidity_gain": "fallback_humidity_gain",
    "humidity_damping": "fallback_humidity_damping",
    "humidity_target_offset_rh": "fallback_humidity_target_offset_rh",
}


def test_service_defaults_are_the_laws_defaults_humidity_terms_included():
    layer = SafetyLayer(Settings(auth_disabled=True))
    assert layer.tuning == FallbackTuning()
    assert {f.name for f in fields(FallbackTuning) if f.name.startswith("humidity")} <= set(EXPOSED)
    for field, setting in EXPOSED.items():
        assert Settings.model_fields[setting].default == getattr(FallbackTuning(), field), field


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
