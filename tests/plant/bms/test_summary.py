"""The demo's phase table: worst step beside the mean, a glossary for every column, the run's provenance;
progress output that stays one line per stage in a pipe."""

from __future__ import annotations

import io

import pytest

from plant.bms.summary import COLUMNS, GLOSSARY, aggregate, format_glossary, format_run_info, run_info
from plant.progress import Stage, progress_mode


def _row(t: float, low: float = 22.0, high: float = 24.0, rh_violation: float = 0.0) -> dict:
    return {
        "zone_air_temperature": t, "temperature_setpoint": (low + high) / 2, "band_low": low,
        "temperature_violation": max(0.0, t - high, low - t), "humidity_violation": rh_violation,
        "it_energy": 25.0, "hvac_energy": 5.0, "water": 50.0, "safety_acted": False, "fallback": False,
    }  # fmt: skip


def test_aggregate_reports_the_worst_step_and_the_coldest_excursion() -> None:
    rows = [_row(23.0), _row(25.5), _row(21.2), _row(23.5, rh_violation=3.0)]
    a = aggregate(rows)
    assert a["violation_C"] == pytest.approx((1.5 + 0.8) / 4)
    assert a["max_violation_C"] == pytest.approx(1.5)
    assert a["max_below_band_C"] == pytest.approx(0.8)
    assert a["max_humidity_violation_RH"] == pytest.approx(3.0)
    assert a["humidity_violation_RH"] == pytest.approx(0.75)
    assert a["pue"] == pytest.approx(1.2)


def test_every_column_has_a_glossary_line() -> None:
    headers = [h for _, h, _, _ in COLUMNS]
    assert set(headers) <= set(GLOSSARY)
    text = format_glossary()
    for h in headers:
        assert any(line.strip().startswith(h) for line in text.splitlines()), h


def test_run_info_names_the_artefacts_of_the_scenario_only() -> None:
    fams = {"families": [
        {"family": "a", "artefact_version": "a-1", "artefact_hash": "0123456789abcdef"},
        {"family": "b", "artefact_version": "b-7", "artefact_hash": "fedcba9876543210"},
    ]}  # fmt: skip
    info = run_info(fams, "smoke", {"a"})
    assert info["artefacts"] == [{"family": "a", "version": "a-1", "hash": "0123456789ab"}]
    line = format_run_info(info)
    assert "a-1" in line and "b-7" not in line and info["date"] in line and line.endswith("(0123456789ab)")


def test_progress_is_one_line_per_stage_in_a_pipe(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DCOPILOT_PROGRESS", raising=False)
    out = io.StringIO()
    assert progress_mode(out) == "lines"
    with Stage(500, "dcopilot", unit="steps", stream=out) as stage:
        for _ in range(500):
            stage.update()
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dcopilot: 500/500 steps in ")
    assert "\r" not in out.getvalue()


def test_progress_mode_follows_the_terminal_and_the_override(monkeypatch: pytest.MonkeyPatch) -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("DCOPILOT_PROGRESS", raising=False)
    assert progress_mode(Tty()) == "bar"
    monkeypatch.setenv("DCOPILOT_PROGRESS", "off")
    out = io.StringIO()
    with Stage(3, "x", stream=out) as stage:
        stage.update(3)
    assert out.getvalue() == ""
