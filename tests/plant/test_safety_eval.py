"""The safety net's measures and bars on a small subset of plant variants (one day each)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.controllers import FallbackController, pi_law
from plant.core import DCManager
from plant.safety_eval import BARS, Case, passes, run_fallback, swing


def test_swing_measures_peak_to_peak_in_two_hour_windows():
    assert swing(np.full(200, 24.0)) == 0.0
    t = 24.0 + 0.5 * np.sin(2 * np.pi * np.arange(200) / 3.0)  # a 3-step limit cycle, amplitude 0.5
    assert swing(t) == pytest.approx(np.ptp(t[:8]), abs=1e-12) and swing(t) > 0.85
    ramp = np.linspace(20.0, 30.0, 101)  # 0.1 C per step: 0.7 C within any 8 steps
    assert swing(ramp) == pytest.approx(0.7)
    assert swing(np.r_[np.full(96, 30.0), np.full(96, 24.0)], skip_steps=97) == 0.0  # day 1 left out


def _closed_loop(controller, days: float = 1.5) -> np.ndarray:
    sim = DCManager(
        "a", [{"server_units": 140.0}], [{"temperature_setpoint": 24.0}], days=days, start_day=180
    )
    sim.reset_one(0, np.random.default_rng(3))
    temps = []
    for _ in range(sim.episode_steps):
        sim.set_actions(controller(sim))
        temps.append(sim.step()["zone_air_temperature"][0])
    return np.array(temps)


def test_swing_fails_a_deliberately_unstable_controller_and_passes_the_fallback():
    fs = DCManager("a", [{"server_units": 120.0}], [{"temperature_setpoint": 24.0}]).spec
    state = {"i": 0.0}

    def hot_pi(sim):  # proportional gain 3 C/C against a plant of static gain ~1 one step later: unstable
        t = sim.physical_obs()[0, fs.obs_names.index("zone_air_temperature")]
        out, state["i"] = pi_law(
            fs, t, 24.0, state["i"], {"kp": 3.0, "ki": 0.5, "offset": 0.0, "airflow": 1.0}
        )
        return np.array([[float(out[n]) for n in fs.action_names]])

    fb = FallbackController("a")
    unstable = swing(_closed_loop(hot_pi), skip_steps=96)
    stable = swing(_closed_loop(lambda sim: fb.act_batch(sim.physical_obs(), sim.psi_arrays)), skip_steps=96)
    assert unstable > BARS["fallback"][2] > stable


@pytest.mark.parametrize("case", [Case(None, "b"), Case("z1-independent", "a", True), Case("z1-light", "a")])
def test_fallback_alone_meets_the_bars_for_a_day(case):
    row = run_fallback(case, days=1.0)
    mean, worst, sw = BARS["fallback"]
    assert row.mean_violation <= mean and row.worst_step <= worst and row.swing <= sw, row
    assert passes(row) and row.fallback_share == 1.0 and row.steps == 96 * 9


def test_the_fallback_costs_at_most_3_percent_over_the_tuned_pi_and_the_table_says_so():
    """Issue 24: parked at full airflow the law cost +50 % HVAC energy over the tuned PI on the nominal plant
    (same scenes and weather); regulated, within +3 % while holding the band the PI holds."""
    from plant.safety_eval import table
    from policy_artefact.fallback_law import FallbackTuning

    case = Case(None, "a")
    row = run_fallback(case, days=1.0)
    assert row.pi is not None and row.vs_pi is not None
    assert row.pi.mean_violation <= BARS["fallback"].mean  # the PI holds the band here: the same SLA
    assert row.vs_pi <= 0.03 and row.mean_violation <= row.pi.mean_violation, row
    parked = run_fallback(case, days=1.0, tuning=FallbackTuning(airflow_floor=1.0, target_offset_c=0.25))
    assert parked.vs_pi is not None and parked.vs_pi > 0.3, parked  # the law before issue 24
    out = table([row])
    assert "vs PI" in out and f"{row.vs_pi:+.1%}" in out
    assert row.to_json()["vs_pi"] == pytest.approx(row.vs_pi)


@pytest.mark.slow
def test_adversarial_policy_behind_the_service_meets_the_bars_for_a_day(tmp_path):
    """A policy that always asks for the warmest supply air at the lowest airflow, served by a real service
    over HTTP: the safety layer alone must hold the zone (two variants, three zones each, one day)."""
    from pathlib import Path

    from plant.safety_eval import _service_runs, adversarial_artefact

    root = Path(__file__).resolve().parents[2] / "models"
    adversarial_artefact(root / "a", tmp_path / "models" / "a")
    rows = _service_runs([Case(None, "a"), Case("z1-light", "a")], "adversarial", tmp_path / "models", tmp_path,
                         1.0, 8, 180)  # fmt: skip
    mean, worst, _ = BARS["adversarial"]
    for row in rows:
        assert row.mean_violation <= mean and row.worst_step <= worst, row
        # with the BMS's read-back of the active setpoints the envelope holds these zones from the first step
        # (before it, a first step from the assumed full airflow handed them off); the fallback may idle
        assert row.fallback_share < 0.1, row
        # every fallback step is given a reason, and only SLA reasons can put a sound plant on the fallback
        assert row.fallback_reasons is not None and row.fallback_per_zone is not None, row
        assert set(row.fallback_reasons) <= {"sla_violation", "recovering", "policy_distrusted"}, row
        assert sum(row.fallback_reasons.values()) >= row.fallback_share - 1e-9
        assert np.mean(row.fallback_per_zone) == pytest.approx(row.fallback_share)
        assert row.objective > 0.0 and row.hvac_kwh > 0.0


def test_stats_report_the_share_of_steps_out_of_band_beside_mean_and_worst():
    from plant.safety_eval import stats, table

    viol = np.zeros((10, 2))
    viol[4, 0], viol[7, 1] = 0.3, 0.05  # 2 of the 16 measured steps out of band, after 2 settle steps
    temps = np.full((10, 2), 24.0)
    r = stats(Case(None, "a"), "fallback", temps, viol, np.ones((10, 2)), settle=2)
    assert r.out_of_band == pytest.approx(2 / 16) and r.worst_step == pytest.approx(0.3)
    assert r.mean_violation == pytest.approx(0.35 / 16)
    assert "12.5%" in table([r])


def test_stats_objective_is_the_family_objective_per_kwh_of_it_after_the_settle_steps():
    """Family e weighs water at plant.spec.WATER_KWH_PER_L per litre: scene 0 uses 2 kWh HVAC + 4 L per
    step on 10 kWh of IT, scene 1 twice the HVAC; settle steps (100 kWh HVAC) are left out."""
    from plant.safety_eval import stats, table
    from plant.spec import WATER_KWH_PER_L

    hvac = np.tile([2.0, 4.0], (10, 1))
    hvac[:2] = 100.0
    water, it = np.full((10, 2), 4.0), np.full((10, 2), 10.0)
    z = np.zeros((10, 2))
    r = stats(Case(None, "e"), "policy", z + 24.0, z, z, settle=2, energy=(hvac, water, it))
    want = np.mean([(2.0 + 4.0 * WATER_KWH_PER_L) / 10.0, (4.0 + 4.0 * WATER_KWH_PER_L) / 10.0])
    assert r.objective == pytest.approx(want) and r.hvac_kwh == pytest.approx(8 * 6.0)
    assert f"{want:.4f}" in table([r])


def test_family_c_runs_the_zone_2_plants_with_every_humidity_setpoint_and_reports_rh():
    from plant.safety_eval import (
        GRID,
        HUMIDITY_SETPOINTS,
        SERVICE_GRID,
        SETPOINTS,
        cases,
        humidity_setpoint,
        stats,
        table,
    )

    chosen = cases(None, "c")
    assert {c.family for c in chosen} == {"c"} and chosen[0].name == "nominal-zone2"
    assert all(c.variant is None or c.variant.startswith("z2-") for c in chosen) and len(chosen) >= 4
    pairs = {(s, humidity_setpoint(m, s)) for m, s in GRID}
    assert pairs == {(s, h) for s in SETPOINTS for h in HUMIDITY_SETPOINTS}  # each T meets each RH setpoint
    assert {humidity_setpoint(m, s) for m, s in SERVICE_GRID} == set(HUMIDITY_SETPOINTS)
    rh = np.full((10, 2), 55.0)
    hv = np.zeros((10, 2))
    hv[5, 1] = 1.5
    r = stats(
        Case(None, "c"), "fallback", np.full((10, 2), 24.0), np.zeros((10, 2)), np.ones((10, 2)), 2, (rh, hv)
    )
    h = r.humidity
    assert h is not None
    assert h.worst_step == 1.5 and h.out_of_band == pytest.approx(1 / 16)
    assert h.mean_violation == pytest.approx(1.5 / 16) and h.swing == 0.0
    assert "worst %RH" in table([r]) and "1.50" in table([r])


def test_row_json_keeps_the_keys_and_order_of_safety_eval_json():
    """safety_eval.json is unchanged by the typed row: the same keys in the same order, absent ones left out."""
    from plant.safety_eval import stats

    z = np.zeros((10, 2))
    base = stats(Case(None, "a"), "fallback", z + 24.0, z, z + 1.0, settle=2)
    assert list(base.to_json()) == [
        "variant", "family", "heldout", "mode", "mean_violation", "worst_step", "out_of_band", "swing",
        "fallback_share", "steps",
    ]  # fmt: skip
    full = stats(Case(None, "c"), "policy", z + 24.0, z, z, 2, (z + 55.0, z), (z + 1.0, z, z + 10.0))
    full.fallback_reasons, full.fallback_per_zone = {"stale": 0.5}, [0.0, 1.0]
    out = full.to_json()
    assert list(out)[10:] == [
        "humidity_mean_violation", "humidity_worst_step", "humidity_out_of_band", "humidity_swing", "objective",
        "hvac_kwh", "fallback_reasons", "fallback_per_zone",
    ]  # fmt: skip
    assert out["fallback_reasons"] == {"stale": 0.5} and out["steps"] == 16 and out["heldout"] is False


def test_the_plot_draws_the_bars_from_bars(monkeypatch):
    """One line per distinct bar, labelled with the modes that share it; a changed bar moves its line."""
    from plant.safety_eval import figure as plot_module
    from plant.safety_eval.rows import Bar

    assert plot_module.bar_lines("worst") == [
        (0.5, "bar: fallback 0.5"),
        (0.8, "bar: policy/adversarial 0.8"),
    ]
    assert plot_module.bar_lines("swing") == [(0.6, "bar: fallback 0.6")]
    monkeypatch.setitem(plot_module.BARS, "policy", Bar(0.1, 0.7, 0.9))
    assert plot_module.bar_lines("worst") == [
        (0.5, "bar: fallback 0.5"), (0.7, "bar: policy 0.7"), (0.8, "bar: adversarial 0.8"),
    ]  # fmt: skip
    assert plot_module.bar_lines("swing") == [(0.6, "bar: fallback 0.6"), (0.9, "bar: policy 0.9")]


def test_loop_margins_use_the_laws_transfer_function():
    """C(z) of policy_artefact.fallback_transfer is the law's velocity PI: a unit step of zone error moves
    the supply setpoint by gain + damping at once and gain per step after (the law's own arithmetic)."""
    from policy_artefact.fallback_law import FallbackTuning
    from policy_artefact.fallback_transfer import supply_transfer

    t = FallbackTuning()
    # C(z) = sum_k c_k z^-k with c_0 = gain + damping, c_k = gain (k >= 1): compare on a circle |z| = 2
    z = 2.0 * np.exp(1j * np.linspace(0.1, 3.0, 7))
    series = (t.gain + t.damping) + sum(t.gain * z ** (-k) for k in range(1, 200))
    assert np.allclose(supply_transfer(z, t), series)


def test_a_supervisory_rooms_loop_is_given_the_fallback_laws_target():
    """As the service wires a supervisory zone under its fallback (loop_setpoint = the law's target): the
    site loop and the law aim at one temperature. With the loop left at the SLA setpoint, 0.3 C below the
    law's target, the loop ran the fan up: +27 % HVAC energy over the tuned PI; now below it, in band."""
    row = run_fallback(Case("z1-light-contained-steps-supervisory", "a"), days=1.0)
    assert row.mean_violation <= BARS["fallback"].mean and row.worst_step <= BARS["fallback"].worst, row
    assert row.vs_pi is not None and row.vs_pi < 0.03, row
