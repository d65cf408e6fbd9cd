"""Physics: energy balance, analytic steady state, monotonic responses, numerics, water."""

from __future__ import annotations

import numpy as np
import pytest

from plant import kernel_layout as kl
from plant.core import DCManager
from plant.scene import load_scene
from plant.spec import FAMILIES, get_family


def run_constant(family, mus, psis, action, days=1.0, seed=0, **kw):
    """Run scenes with one constant physical action each; returns metrics stacked as (steps, n)."""
    sim = DCManager(family, mus, psis, days=days, **kw)
    for i in range(sim.n):
        sim.reset_one(i, np.random.default_rng(seed))
    act = np.asarray(action, dtype=float)
    if act.ndim == 1:
        act = np.tile(act, (sim.n, 1))
    hist: dict[str, list] = {}
    for _ in range(sim.episode_steps):
        sim.set_actions(act)
        for k, v in sim.step().items():
            hist.setdefault(k, []).append(v.copy())
    return {k: np.array(v) for k, v in hist.items()}, sim


def test_room_energy_balance_closes_over_three_days() -> None:
    h, _ = run_constant("c", [130], [{"temperature_setpoint": 24, "humidity_setpoint": 55}], [17.0, 0.7, 0.5],
                        days=3)  # fmt: skip
    stored = h["room_stored_heat"].sum()
    net = (h["room_heat_in"] - h["supply_heat_removed"] + h["envelope_heat_in"]).sum()
    it_kj = h["it_energy"].sum() * 3600.0
    assert abs(stored - net) < 0.01 * it_kj
    # and the coil removes (over days) what the room gains: sensible supply removal ~ IT + fan + envelope
    assert h["supply_heat_removed"].sum() == pytest.approx(
        (h["room_heat_in"] + h["envelope_heat_in"]).sum() - stored, rel=1e-6
    )


def test_steady_state_matches_analytic_solution(flat_workload) -> None:
    scene = load_scene("zone1")
    room = dict(scene.room, envelope_ua=0.0, outdoor_air_flow=1e-3)
    scene = type(scene)(**{**scene.__dict__, "room": room})
    h, sim = run_constant("a", [120], [24.0], [18.0, 0.8], days=2, scene=scene, workload=flat_workload)
    p = sim.params
    m = 0.8 * p[kl.P_M_CRAC]
    p_it = 120 * (p[kl.P_IDLE] + 0.6 * (p[kl.P_PEAK] - p[kl.P_IDLE]))
    p_fan = p[kl.P_FAN] * 0.8**3
    cp = 1.006 + 1.86 * sim.state[0, kl.S_W]
    g_env = 1e-3 * cp
    t_out = h["outdoor_dry_bulb"][-1, 0]
    ta = (m * cp * 18.0 + g_env * t_out + p_it + p_fan) / (m * cp + g_env)
    tm = ta + (1 - p[kl.P_F_AIR]) * p_it / p[kl.P_K_MASS]
    assert h["zone_air_temperature"][-1, 0] == pytest.approx(ta, abs=0.02)
    assert sim.state[0, kl.S_TM] == pytest.approx(tm, abs=0.02)
    assert h["it_power"][-1, 0] == pytest.approx(p_it, rel=1e-9)
    assert h["crac_fan_power"][-1, 0] == pytest.approx(p_fan, rel=1e-9)  # affinity law: cube of flow


def test_more_servers_warmer_zone() -> None:
    h, _ = run_constant("a", [100, 125, 150], [24.0] * 3, [18.0, 0.7])
    t = h["zone_air_temperature"].mean(axis=0)
    assert t[0] < t[1] - 0.3 and t[1] < t[2] - 0.3
    assert np.all(np.diff(h["it_power"].mean(axis=0)) > 10.0)


def test_higher_supply_temperature_saves_chiller_power_and_warms_zone() -> None:
    acts = np.array([[15.0, 0.8], [17.0, 0.8], [19.0, 0.8]])
    h, _ = run_constant("a", [120] * 3, [24.0] * 3, acts)
    chiller = h["chiller_power"].mean(axis=0)
    t = h["zone_air_temperature"].mean(axis=0)
    assert np.all(np.diff(chiller) < -0.5)
    assert np.all(np.diff(t) > 1.0)


def test_more_tower_fan_cools_condenser_water_and_costs_fan_power() -> None:
    acts = np.array([[17.0, 0.8, 10.0, f] for f in (0.3, 0.6, 1.0)])
    h, _ = run_constant("d", [120] * 3, [24.0] * 3, acts)
    tcw = h["condenser_water_temperature"].mean(axis=0)
    fan = h["tower_fan_power"].mean(axis=0)
    assert np.all(np.diff(tcw) < -0.3)
    assert np.all(np.diff(fan) > 0.5)
    # lower condenser water -> better COP -> less chiller power
    assert np.all(np.diff(h["chiller_power"].mean(axis=0)) < 0.0)


def test_dehumidifier_lowers_rh_and_humidifier_raises_it() -> None:
    acts = np.array([[17.0, 0.7, d] for d in (-1.0, 0.0, 1.0)])
    h, _ = run_constant("b", [120] * 3, [24.0] * 3, acts)
    rh = h["zone_relative_humidity"].mean(axis=0)
    assert rh[0] > rh[1] + 2.0 > rh[2] + 4.0
    assert h["dehumidifier_power"].mean(axis=0)[2] > 1.0


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_action_changes_some_state(family: str) -> None:
    fs = get_family(family)
    base = np.array([0.5 * (v.low + v.high) for v in fs.actions])
    acts = [base.copy()]
    for j, v in enumerate(fs.actions):
        a = base.copy()
        a[j] = v.high if v.name != "supply_air_temperature_setpoint" else v.low + 3.0
        acts.append(a)
    h, _ = run_constant(family, [125] * len(acts), [fs.parse_psi([24.0, 55.0][: len(fs.psi)])] * len(acts),
                        np.array(acts), days=0.5)  # fmt: skip
    watched = ["zone_air_temperature", "zone_relative_humidity", "hvac_power", "water",
               "condenser_water_temperature"]  # fmt: skip
    for j, v in enumerate(fs.actions, start=1):
        change = max(
            np.abs(h[k][:, j] - h[k][:, 0]).mean() / (np.abs(h[k][:, 0]).mean() + 1e-9) for k in watched
        )
        assert change > 0.005, f"action {v.name} of family {family} has no measurable effect"


def test_air_node_is_stiff_and_substep_halving_converges() -> None:
    sim = DCManager("a", [150], [22.0])
    p = sim.params
    ca, cm, k = p[kl.P_C_AIR], p[kl.P_C_MASS], p[kl.P_K_MASS]
    g = p[kl.P_M_CRAC] * 1.006 + p[kl.P_UA]
    a = np.array([[-(k + g) / ca, k / ca], [k / cm, -k / cm]])
    lam = np.linalg.eigvals(a)
    assert 1.0 / np.abs(lam).max() < 60.0  # air time constant well under a minute
    assert np.abs(1.0 + lam * 60.0).max() > 1.0  # explicit Euler at 60 s sub-steps would diverge
    means = []
    for sub in (60.0, 30.0, 15.0):
        h, _ = run_constant("a", [150], [22.0], [15.5, 0.9], substep_seconds=sub)
        assert np.all(np.isfinite(h["zone_air_temperature"]))
        means.append(h["zone_air_temperature"].mean())
    assert abs(means[0] - means[1]) < 0.02
    assert abs(means[1] - means[2]) < 0.02


def test_evaporation_per_kwh_rejected_is_physical() -> None:
    h, _ = run_constant("d", [120] * 2, [24.0] * 2, np.array([[17.0, 0.8, 10.0, 0.6]] * 2), days=2, seed=3)
    rejected_kwh = h["heat_rejected"].sum() * 0.25
    evap_per_kwh = h["evaporation"].sum() / rejected_kwh
    # latent heat ~2450 kJ/kg bounds all-latent rejection at 1.47 L/kWh; towers run ~1.0-1.8 L/kWh
    assert 0.9 < evap_per_kwh < 1.9
    assert h["blowdown"].sum() == pytest.approx(h["evaporation"].sum() / 3.0, rel=1e-6)  # 4 cycles
    assert np.all(h["water"] >= h["evaporation"])
    wue = h["water"].sum() / h["it_energy"].sum()
    assert 0.5 < wue < 4.0
