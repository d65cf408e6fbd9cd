"""Identification a site can trust (issue 25): the contained-aisle inlet, the metered fan overriding the
template, extrapolated parameters marked with their range, the fit-quality section and the report file.

One 8-day log of the light contained-aisle step-load variant (z1-light-contained-steps: r = 0.1, 8 %/K
above 23 C, no idle floor, utilisation 0.5..1) is generated once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant.identify.cli import run_identify
from plant.identify.fit import FitOptions, identify
from plant.identify.generate import simulate_log, write_log
from plant.identify.parameters import mu_of_scene
from plant.identify.quality import bound_hits, correlations, day_modes, extrapolations
from plant.identify.report_file import read_provenance
from plant.identify.trendlog import load_point_map, read_trend_log
from plant.scene import load_scene
from plant.variants import variant_scene

VARIANT = "z1-light-contained-steps"


@pytest.fixture(scope="module")
def site_log(tmp_path_factory) -> tuple[Path, Path]:
    series = simulate_log("a", variant_scene(VARIANT, "a"), 120.0, days=8.0, seed=2, site_days=2.0)
    path = write_log(series, tmp_path_factory.mktemp("site") / "site.csv", seed=2, gaps=1)
    return path, path.with_suffix(".points.yaml")


@pytest.fixture(scope="module")
def ident(site_log):
    path, points = site_log
    return identify(read_trend_log(path, load_point_map(points)), load_scene("zone1"),
                    FitOptions(holdout_days=2, bootstrap=2))  # fmt: skip


def test_the_log_has_the_rack_inlet_and_the_metered_fan(site_log):
    doc = load_point_map(site_log[1])
    assert doc["points"]["rack_inlet_temperature"] == {"column": "RACK-INLET-AVG", "unit": "F"}
    assert doc["points"]["crac_fan_power"] == {"column": "CRAC1-FAN-KW", "unit": "kW"}


def test_nominal_plant_log_has_no_rack_inlet_column():
    series = simulate_log("a", load_scene("zone1"), 120.0, days=0.1, seed=0)
    assert "rack_inlet_temperature" not in series and "crac_fan_power" in series


def test_contained_aisle_and_metered_fan_are_identified(ident):
    truth = mu_of_scene(variant_scene(VARIANT, "a"), 120.0)
    sc = variant_scene(VARIANT, "a")
    assert ident.recirculation == pytest.approx(0.1, abs=0.02)
    assert ident.fan_source == "metered"
    assert ident.room.fan_kw == pytest.approx(float(sc.acu["design_fan_power"]), rel=0.03)
    # the bar: every mu parameter within 10 % of the truth (0.03 / 0.3 %/K where it is ~0) or extrapolated
    est, tru = ident.mu.as_dict(), truth.as_dict()
    floor = {"idle_fraction": 0.03, "inlet_sensitivity": 0.3}
    # thermal_capacity is the known miss (issue 25 report): a 7.5 s mass node under 15-minute samples is
    # reported not identifiable (c_mass and k_mass correlated +1.00 in the fit-quality section)
    assert not ident.identified["thermal_capacity"]
    assert any(n.startswith("thermal_capacity: the fitted mass node settles in") for n in ident.notes)
    for name, t in tru.items():
        if name == "thermal_capacity":
            continue
        ok = abs(est[name] - t) <= max(0.1 * abs(t), floor.get(name, 0.0))
        assert ok or ident.is_extrapolated(name), (name, est[name], t)
    assert max(ident.holdout_rmse) <= 0.3


def test_extrapolated_parameters_are_marked_with_their_range(ident):
    marks = {e.parameter: e for e in ident.extrapolated}
    # utilisation 0.5..1 only: the idle floor at 0 is the line extended
    assert marks["idle_fraction"].quantity == "workload_utilisation"
    assert marks["idle_fraction"].low == pytest.approx(0.5, abs=0.02)
    # the supply-fed inlet never came within 1 K of 25 C: the slope and the load stated there
    assert marks["inlet_sensitivity"].quantity == "server_inlet_temperature"
    assert marks["inlet_sensitivity"].high < 24.0
    assert "it_design_load" in marks
    # the logged-range design load is below the one extrapolated to 25 C (the servers' power rises with it)
    assert ident.design_load_logged < ident.mu.it_design_load


def test_fit_quality_reports_modes_and_correlations(ident):
    modes = {m.mode: m for m in ident.modes}
    assert set(modes) == {"site controls", "excitation"}
    assert len(modes["site controls"].days) == 2
    assert all(m.rmse_worst <= 0.3 for m in ident.modes)
    assert any({a, b} == {"c_mass", "k_mass"} for a, b, _ in ident.correlated)


def test_extrapolation_rules():
    t = np.array([20.0, 24.5])
    assert extrapolations(np.array([0.05, 0.9]), t) == []
    marks = extrapolations(np.array([0.3, 0.9]), np.array([18.0, 21.0]))
    assert {e.parameter for e in marks} == {"idle_fraction", "inlet_sensitivity", "it_design_load",
                                            "airflow_per_it_kw"}  # fmt: skip
    days = np.repeat(np.arange(4), 96)
    tsa = np.where(days >= 2, np.tile(np.repeat([17.0, 18.5], 4), 48), 17.5)
    assert day_modes(tsa, days, [0, 1, 2, 3]) == {0: "site controls", 1: "site controls", 2: "excitation",
                                                  3: "excitation"}  # fmt: skip


def test_cli_writes_scene_provenance_and_report(site_log, tmp_path, capsys):
    path, points = site_log
    out = tmp_path / "site.yaml"
    assert run_identify(path, points, "a", out, holdout_days=2, bootstrap=2) == 0
    prov = read_provenance(out)
    assert prov is not None
    assert {e.parameter for e in prov.extrapolated} >= {"idle_fraction", "inlet_sensitivity"}
    sc = load_scene(out)
    assert sc.room["rack_inlet_recirculation"] == pytest.approx(0.1, abs=0.02)
    assert float(sc.acu["design_fan_power"]) == pytest.approx(
        30.0, rel=0.03
    )  # metered, not the template's 15
    md = (tmp_path / "site.report.md").read_text()
    assert "## Extrapolated parameters" in md and "| idle_fraction | workload_utilisation |" in md
    for png in ("site.report.freerun.png", "site.report.fit.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
        assert f"]({png})" in md
    printed = capsys.readouterr().out
    assert "fit quality:" in printed and "extrapolated: idle_fraction" in printed


def test_bound_hits_and_correlations():
    lo, hi = np.log([1.0, 1.0]), np.log([800.0, 50.0])
    hits = bound_hits(("k_mass", "g_env"), np.array([np.log(800.0), np.log(10.0)]), lo, hi)
    assert [(h.name, h.side) for h in hits] == [("k_mass", "upper")] and hits[0].bound == pytest.approx(800.0)
    rng = np.random.default_rng(0)
    x = rng.normal(size=200)
    jac = np.stack([x, x + 1e-3 * rng.normal(size=200), rng.normal(size=200)], axis=1)
    pairs = correlations(("a", "b", "c"), jac)
    assert [(p[0], p[1]) for p in pairs] == [("a", "b")] and abs(pairs[0][2]) > 0.99


def test_plant_onboard_points_to_offline(capsys):
    from plant.__main__ import main

    assert main(["onboard", "--family", "a"]) == 2
    assert "python -m offline onboard --family a" in capsys.readouterr().err


def test_acceptance_runs_an_artefact_with_previous_actions_and_context(site_log):
    """Regression: the acceptance built the plain family interface (9 observations) for an artefact with
    previous-action and plant-context inputs (12, the recorded recipe); the committed models/a has them."""
    from offline.onboarding import acceptance

    path, points = site_log
    root = Path(__file__).resolve().parents[2]
    scene = root / "plant" / "scenes" / "zone1.yaml"
    acc = acceptance(root / "models" / "a", scene, path, points, "a", 120.0, 24.0)
    assert acc.steps >= 760 and acc.logged_hvac_kwh > 0 and acc.hvac_kwh > 0
    assert 0.0 <= acc.mean_violation_c <= acc.worst_violation_c
