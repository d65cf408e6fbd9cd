"""Psychrometrics against psychrolib (ASHRAE reference implementation) and the shipped EPW weather."""

from __future__ import annotations

import numpy as np
import psychrolib
import pytest

from plant import psychro
from plant.weather import WeatherError, load_weather, read_epw

psychrolib.SetUnitSystem(psychrolib.SI)


@pytest.mark.parametrize("t", [5.0, 18.0, 22.0, 27.0, 35.0])
@pytest.mark.parametrize("rh", [0.2, 0.45, 0.6, 0.9])
def test_rh_and_humidity_ratio_match_psychrolib(t: float, rh: float) -> None:
    p = 101325.0
    w_ref = psychrolib.GetHumRatioFromRelHum(t, rh, p)
    w = psychro.humidity_ratio_from_rh(t, rh, p)
    assert w == pytest.approx(w_ref, rel=1e-3)
    # round trip and RH within 0.5 %RH of the reference
    assert 100 * psychro.relative_humidity(t, w_ref, p) == pytest.approx(100 * rh, abs=0.5)
    assert psychro.wet_bulb_temperature(t, w_ref, p) == pytest.approx(
        psychrolib.GetTWetBulbFromHumRatio(t, w_ref, p), abs=0.05
    )
    assert psychro.enthalpy(t, w_ref) == pytest.approx(
        psychrolib.GetMoistAirEnthalpy(t, w_ref) / 1000, rel=1e-3
    )


def test_saturation_pressure_matches_published_table() -> None:
    # ASHRAE Fundamentals table 3: 20 C -> 2.3389 kPa, 30 C -> 4.2467 kPa, -10 C (ice) -> 0.25987 kPa
    assert psychro.saturation_pressure(20.0) == pytest.approx(2338.9, rel=2e-4)
    assert psychro.saturation_pressure(30.0) == pytest.approx(4246.7, rel=2e-4)
    assert psychro.saturation_pressure(-10.0) == pytest.approx(259.87, rel=5e-4)


def test_tampa_weather_is_hot_and_humid() -> None:
    wx = load_weather()
    assert "Tampa" in wx.location
    assert wx.dry_bulb.shape == (8760,)
    summer = slice(24 * 181, 24 * 243)  # July-August
    assert 26.0 < wx.dry_bulb[summer].mean() < 31.0
    assert wx.dew_point[summer].mean() > 21.0
    assert np.all(wx.wet_bulb <= wx.dry_bulb + 1e-6)
    assert wx.dry_bulb.min() < 5.0  # winter cold fronts exist


def test_bad_epw_is_refused(tmp_path) -> None:
    f = tmp_path / "x.epw"
    f.write_text("not,an,epw\n")
    with pytest.raises(WeatherError, match="not an EPW"):
        read_epw(f)
    with pytest.raises(WeatherError, match="does not exist"):
        read_epw(tmp_path / "missing.epw")
