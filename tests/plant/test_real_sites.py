"""Real-site plant features (issue 24): light rooms, contained aisles, step loads, cooling sizing, the site's
own fan loop (supervisory integration), and the bit-identity of every scene written before them."""

from __future__ import annotations

import copy
import hashlib

import numpy as np
import pytest
import yaml

from plant import kernel_layout as kl
from plant import physics, psychro
from plant.core import DCManager, PlantError
from plant.scene import Scene, SceneError, apply_overlay, parse_scene
from plant.variants import VARIANT_DIR, get_variant
from plant.workload import WorkloadConfig

LIGHT = "z1-light-contained-steps"
LIGHT_SUP = "z1-light-contained-steps-supervisory"
FLAT = WorkloadConfig(base_low=0.6, base_high=0.6, diurnal_amplitude_low=0.0, diurnal_amplitude_high=0.0,
                      weekend_drop=0.0, burst_rate_per_hour=0.0, noise_std=0.0)  # fmt: skip


def site_scene(variant: str = LIGHT, **groups: dict) -> Scene:
    """The variant's scene with `groups` merged into its overrides (a field set to None is removed)."""
    path = VARIANT_DIR / f"{variant}.yaml"
    doc = yaml.safe_load(path.read_text())
    doc.pop("variant")
    over = copy.deepcopy(doc["overrides"])
    for g, fields in groups.items():
        if fields is None:
            over.pop(g, None)
            continue
        over.setdefault(g, {}).update(fields)
    doc["overrides"] = over
    return parse_scene(apply_overlay(doc, str(path)), variant)


def trace(sim: DCManager, seconds: float, util: float, tsa: float, flow: float, loop_sp: float = 24.0,
          h: float = 15.0) -> dict[str, np.ndarray]:  # fmt: skip
    """Zone 0 of `sim` advanced `seconds` in kernel calls of `h` s (one sub-step each): the trajectory at
    sub-step resolution (the 900 s step's sub-steps are the same exact solves)."""
    p = sim.params.copy()
    p[kl.P_SUBDIV] = 1.0
    act = np.zeros((1, kl.N_ACT))
    act[0, kl.A_TSA], act[0, kl.A_FLOW], act[0, kl.A_LOOP_SP] = tsa, flow, loop_sp
    act[0, kl.A_TOWER] = p[kl.P_TW_DEFAULT]
    out = np.zeros((1, kl.N_OUT))
    zone, inlet, air = [], [], []
    for _ in range(round(seconds / h)):
        physics.dc_step(p, sim.state[:1], act, sim.servers[:1], np.array([util]), sim.minute[:1], sim.wx, 0,
                        1, h, out)  # fmt: skip
        sim.minute[:1] += h / 60.0
        zone.append(out[0, kl.O_TA])
        inlet.append(out[0, kl.O_INLET])
        air.append(out[0, kl.O_FLOW])
    return {"zone": np.array(zone), "inlet": np.array(inlet), "flow": np.array(air)}


def fresh(scene: Scene | str, servers: float = 120.0, sp: float = 24.0, days: float = 1.0, **kw) -> DCManager:
    kw.setdefault("start_day", 180)
    sim = DCManager("a", [servers], [sp], days=days, **({"variant": scene} if isinstance(scene, str) else {"scene": scene}), **kw)  # fmt: skip
    sim.reset_one(0, np.random.default_rng(0))
    return sim


# --- the scenes written before: bit for bit ----------------------------------------------------------------
# sha256 of 3 days of outputs (the 27 outputs that existed), observations and violations under fixed random
# actions, captured on main (ff19ccc) before any of this existed (/tmp script in the branch's report)
GOLDEN = {
    "a:nominal": "54a271ca6136ed20cf845b81bf046be849ab2f3c0acdb4555fa6d42c10a94cbc",
    "c:nominal": "f1ba27a5ff09ea0bf75fc8832ac6c6f00adb4c539fe6dfdb018ba1ded8f9abe5",
    "a:z1-combined": "c505d38af5d43c1f224b64a0d370387ac5bc692bb155b66dd90a2ede39e19a43",
    "a:z1-server-fans": "f0218e7d32ee97b84798428fea0d58d806dfee6ae1fb4002a69adcce7e564543",
    "c:z2-fans": "eb29039aa64311869f0a05eeb165abbc9104429a82738c941051189624ba2d22",
    "e:z1-weak-coil": "74d9942468812e9496396e4a05f54faebbea44d515eba615d252c8a7a5208bac",
}


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_existing_scenes_are_bit_identical_to_before(case: str) -> None:
    fam, var = case.split(":")
    psi = [{"temperature_setpoint": t, "humidity_setpoint": hs} if fam in "bc" else {"temperature_setpoint": t}
           for t, hs in ((23.0, 55.0), (26.0, 52.0))]  # fmt: skip
    sim = DCManager(fam, [{"server_units": 110}, {"server_units": 145}], psi, days=3,
                    variant=None if var == "nominal" else var, start_day=170)  # fmt: skip
    rng = np.random.default_rng(7)
    for i in range(sim.n):
        sim.reset_one(i, rng)
    h = hashlib.sha256()
    lo = np.array([v.low for v in sim.spec.actions])
    hi = np.array([v.high for v in sim.spec.actions])
    arng = np.random.default_rng(11)
    h.update(sim.physical_obs().tobytes())
    for _ in range(sim.episode_steps):
        sim.set_actions(lo + (hi - lo) * arng.uniform(0, 1, (sim.n, len(lo))))
        m = sim.step()
        h.update(np.ascontiguousarray(sim.out[:, :27]).tobytes())
        h.update(sim.physical_obs().tobytes())
        h.update(m["temperature_violation"].tobytes())
    assert h.hexdigest() == GOLDEN[case]
    # the new outputs of an open, direct room: the inlet is the zone air, the airflow the clipped command
    assert np.array_equal(sim.out[:, kl.O_INLET], sim.out[:, kl.O_TA])
    assert np.allclose(sim.out[:, kl.O_FLOW], np.clip(sim.applied_actions[:, 1], 0.3, 1.0), rtol=1e-12)


# --- light rooms -------------------------------------------------------------------------------------------
def test_light_room_answers_a_supply_step_with_the_analytic_time_constant() -> None:
    """tau = C / (m c_p + UA + m_oa c_p), C = air + equipment node (the 7.5 s equipment node is lumped)."""
    scene = site_scene(rack={"inlet_sensitivity": {"value": 0.0, "unit": "1/K"}}, workload=None)
    sim = fresh(scene)
    trace(sim, 3600.0, 0.6, 20.0, 0.6, h=5.0)  # settle at 20 C supply
    t0 = sim.state[0, kl.S_TA]
    z = trace(sim, 1200.0, 0.6, 17.0, 0.6, h=5.0)["zone"]
    p = sim.params
    cp = psychro.CP_AIR + psychro.CP_VAP * sim.state[0, kl.S_W]
    tau = (p[kl.P_C_AIR] + p[kl.P_C_MASS]) / (0.6 * p[kl.P_M_CRAC] * cp + p[kl.P_UA] + p[kl.P_M_OA] * cp)
    drop = t0 - z[-1]
    t = 5.0 * (1 + np.arange(z.size))
    t63 = float(np.interp(0.632 * drop, t0 - z, t))
    assert 60.0 < tau < 300.0  # minutes, not the ~70-minute mass mode of the nominal room
    assert t63 == pytest.approx(tau, rel=0.08)
    assert drop == pytest.approx(3.0, abs=0.1)
    assert (p[kl.P_C_AIR] + p[kl.P_C_MASS]) / 1000.0 == pytest.approx(0.051 * 61.8, rel=0.05)


@pytest.mark.parametrize("variant", [LIGHT, LIGHT_SUP])
def test_substep_halving_leaves_the_light_room_trajectory(variant: str) -> None:
    zones = []
    for sub in (60.0, 30.0):
        sim = fresh(variant, substep_seconds=sub)
        arng = np.random.default_rng(3)
        z = []
        for _ in range(sim.episode_steps):
            sim.set_actions(np.array([[arng.uniform(16.0, 22.0), arng.uniform(0.3, 1.0)]]))
            z.append(sim.step()["zone_air_temperature"][0])
        zones.append(np.array(z))
    assert np.isfinite(zones[0]).all() and np.ptp(zones[0]) > 1.0  # the room does move
    assert np.abs(zones[0] - zones[1]).max() < 0.01


# --- contained aisles --------------------------------------------------------------------------------------
def test_contained_rack_inlet_is_supply_plus_recirculated_zone_air() -> None:
    sim = fresh(LIGHT, workload=FLAT)
    for _ in range(8):
        sim.set_actions(np.array([[18.0, 0.5]]))
        m = sim.step()
    tsa, zone, inlet = (m[k][0] for k in ("supply_air_temperature", "zone_air_temperature",
                                          "rack_inlet_temperature"))  # fmt: skip
    assert tsa == pytest.approx(18.0, abs=1e-9) and zone > tsa + 2.0
    assert inlet == pytest.approx(tsa + 0.1 * (zone - tsa), abs=1e-9)


def test_it_power_follows_the_inlet_above_the_knee_not_the_zone() -> None:
    # warm supply: inlet above the 23 C knee, power x (1 + 0.08 (inlet - 23))
    sim = fresh(LIGHT, workload=FLAT)
    for _ in range(12):
        sim.set_actions(np.array([[25.0, 1.0]]))
        m = sim.step()
    base = 120 * 1.0 * 0.6
    assert m["rack_inlet_temperature"][0] > 24.0
    assert m["it_power"][0] / base - 1.0 == pytest.approx(
        0.08 * (m["rack_inlet_temperature"][0] - 23.0), rel=2e-3
    )
    # cool supply, warm zone: the contained servers breathe ~20.5 C and draw their rated power exactly,
    # while the same servers in an open room (r = 1) breathe the 24.8 C zone air and draw more
    contained = fresh(LIGHT, workload=FLAT)
    opened = fresh(site_scene(room={"rack_inlet_recirculation": {"value": 1.0, "unit": "1"}}), workload=FLAT)
    for sim in (contained, opened):
        for _ in range(12):
            sim.set_actions(np.array([[20.0, 0.3]]))
            sim.step()
    assert contained.metrics["zone_air_temperature"][0] > 23.5
    assert contained.metrics["rack_inlet_temperature"][0] < 23.0
    assert contained.metrics["it_power"][0] == pytest.approx(base, rel=1e-12)
    z = opened.metrics["zone_air_temperature"][0]
    assert opened.metrics["it_power"][0] == pytest.approx(base * (1 + 0.08 * (z - 23.0)), rel=2e-3)


# --- step loads --------------------------------------------------------------------------------------------
def test_step_schedule_steps_exactly_at_the_boundary_and_is_known_a_step_ahead() -> None:
    scene = site_scene(workload={"batch_jobs_per_day": {"value": 0.0, "unit": "1/day"}})
    sim = fresh(scene, days=2)
    u = sim.schedule[0, : sim.episode_steps]
    hour = (np.arange(u.size) / 4.0) % 24.0
    want = np.select([hour < 7, hour < 9, hour < 18], [0.5, 0.75, 1.0], 0.5)
    assert np.array_equal(u, want)
    # 07:00 is step 28, 09:00 step 36, 18:00 step 72: the 0.5 step down lands inside one control step
    assert u[27] == 0.5 and u[28] == 0.75 and u[35] == 0.75 and u[36] == 1.0
    assert u[71] == 1.0 and u[72] == 0.5 and np.abs(np.diff(u)).max() == 0.5
    j = sim.spec.obs_names.index("workload_next")
    k = sim.spec.obs_names.index("workload_utilisation")
    for step in range(40):
        obs = sim.physical_obs()[0]
        assert obs[k] == u[step] and obs[j] == u[step + 1]
        sim.set_actions(np.array([[18.0, 0.8]]))
        sim.step()


def test_a_half_load_step_doubles_it_power_inside_one_step() -> None:
    scene = site_scene(workload={"step_hours": {"value": [0, 12], "unit": "h"},
                                 "step_levels": {"value": [0.5, 1.0], "unit": "1"},
                                 "batch_jobs_per_day": {"value": 0.0, "unit": "1/day"}})  # fmt: skip
    sim = fresh(scene)
    it = []
    for _ in range(52):
        sim.set_actions(np.array([[17.0, 1.0]]))
        it.append(sim.step()["it_power"][0])
    assert sim.metrics["rack_inlet_temperature"][0] < 23.0  # below the knee: power is linear in u
    assert it[47] == pytest.approx(60.0, rel=1e-12) and it[48] == pytest.approx(120.0, rel=1e-12)


def test_batch_jobs_add_their_utilisation_for_their_hours() -> None:
    scene = site_scene(workload={"batch_jobs_per_day": {"value": 3.0, "unit": "1/day"}})
    sim = DCManager("a", [120], [24.0], days=10, scene=scene, start_day=180)
    sim.reset_one(0, np.random.default_rng(5))
    base = site_scene(workload={"batch_jobs_per_day": {"value": 0.0, "unit": "1/day"}})
    ref = DCManager("a", [120], [24.0], days=10, scene=base, start_day=180)
    ref.reset_one(0, np.random.default_rng(5))
    extra = sim.schedule[0] - ref.schedule[0]
    assert extra.max() > 0.0 and np.all(extra >= -1e-12)
    # every job adds 0.25 (less where the total is clipped at 1.0) in runs of whole 15-minute steps
    on = extra > 1e-12
    assert np.all((np.abs(extra[on] - 0.25) < 1e-12) | (np.abs(sim.schedule[0][on] - 1.0) < 1e-12)
                  | (np.abs(extra[on] - 0.5) < 1e-12))  # fmt: skip
    assert sim.schedule[0].max() <= 1.0


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"step_hours": {"value": [0, 7.1], "unit": "h"}, "step_levels": {"value": [0.5, 1.0], "unit": "1"}},
         r"workload\.step_hours: every hour must fall on a 15-minute step boundary"),
        ({"step_levels": {"value": [0.5, 0.75, 1.2, 0.5], "unit": "1"}},
         r"workload\.step_levels: utilisation must lie in \[0, 1\]"),
        ({"profile": {"value": "square", "unit": "profile"}}, r"workload\.profile: 'square' is not one of"),
        ({"batch_hours": {"value": 1.1, "unit": "h"}}, r"workload\.batch_hours: must be a whole number"),
    ],
)  # fmt: skip
def test_bad_workload_sections_name_the_field(fields: dict, match: str) -> None:
    with pytest.raises(SceneError, match=match):
        site_scene(workload=fields)


# --- cooling sizing ----------------------------------------------------------------------------------------
def test_coil_capacity_limits_the_sensible_cooling() -> None:
    assert get_variant(LIGHT).scene().cooling_sizing == pytest.approx(4.6)
    hot = WorkloadConfig(**{**FLAT.__dict__, "base_low": 0.9, "base_high": 0.9, "ceiling": 0.95})
    sized = site_scene("z1-weak-coil", acu={"coil_capacity": {"value": 120.0, "unit": "kW"}})
    assert sized.with_servers(120).cooling_sizing == pytest.approx(1.0)
    runs = {}
    for name, scene in (("1x", sized), ("unlimited", get_variant("z1-weak-coil").scene())):
        sim = fresh(scene, servers=150, workload=hot)
        h = []
        for _ in range(12):
            sim.set_actions(np.array([[16.0, 1.0]]))
            m = sim.step()
            h.append((m["supply_heat_removed"][0] / 900.0, m["zone_air_temperature"][0]))
        runs[name] = np.array(h)
    # the coil never removes more than its 120 kW (the limit is frozen at each sub-step start, as the coil's
    # other limits: 1 % over while the room warms fastest, in the first step, 0.4 % after)
    assert runs["1x"][0, 0] <= 120.0 * 1.015 and runs["1x"][1:, 0].max() <= 120.0 * 1.005
    assert runs["unlimited"][-1, 0] > 130.0  # unlimited: it removes the ~135 kW of IT and fan heat
    assert runs["1x"][-1, 1] > runs["unlimited"][-1, 1] + 1.0  # and the 1x-sized room runs warmer


# --- the site's own fan loop (supervisory integration) -----------------------------------------------------
def test_local_loop_holds_its_setpoint_through_a_half_load_step_a_held_airflow_does_not() -> None:
    scene = site_scene(LIGHT_SUP, rack={"inlet_sensitivity": {"value": 0.0, "unit": "1/K"}}, workload=None)
    sup = fresh(scene)
    trace(sup, 3600.0, 0.5, 21.0, 0.5)  # settled at half load
    pre = trace(sup, 900.0, 0.5, 21.0, 0.5)
    held_flow = float(pre["flow"][-1])
    assert abs(pre["zone"][-1] - 24.0) < 0.02 and 0.3 < held_flow < 0.6
    after = trace(sup, 900.0, 1.0, 21.0, 0.5)  # the load doubles; the airflow command is ignored
    # at 15 s resolution, through the step: the air node moves ~0.3 K before the loop's next reading
    assert np.abs(after["zone"] - 24.0).max() < 0.7
    assert np.abs(after["zone"][-20:] - 24.0).max() < 0.01 and after["flow"][-1] > 1.6 * held_flow
    # the same room with that airflow held for the 15-minute step (a raw direct command)
    direct = fresh(site_scene(rack={"inlet_sensitivity": {"value": 0.0, "unit": "1/K"}}, workload=None))
    trace(direct, 3600.0, 0.5, 21.0, held_flow)
    assert abs(direct.state[0, kl.S_TA] - 24.0) < 0.1  # the same operating point before the step
    raw = trace(direct, 900.0, 1.0, 21.0, held_flow)
    assert raw["zone"][-1] - 24.0 > 2.5 and np.all(raw["flow"] == held_flow)  # out of the 1 K band


def test_local_loop_limits_and_anti_windup() -> None:
    sup = fresh(LIGHT_SUP, workload=FLAT)
    low = trace(sup, 1800.0, 0.6, 17.0, 0.5, loop_sp=15.0)  # unreachable: the loop saturates at max
    assert low["flow"][-1] == 1.0 and low["zone"].min() > 15.5
    back = trace(sup, 60.0, 0.6, 17.0, 0.5, loop_sp=30.0)
    # the integrator stayed clamped at the limit: the loop leaves full airflow at once, no wind-up delay
    assert back["flow"][0] < 1.0 and back["flow"][-1] == pytest.approx(0.3)


def test_supervisory_zone_ignores_the_airflow_action_and_reads_back_the_achieved_airflow() -> None:
    runs = []
    for flow in (0.3, 1.0):
        sim = fresh(LIGHT_SUP)
        sim.set_loop_setpoint(23.5)
        z = []
        for _ in range(40):
            sim.set_actions(np.array([[20.0, flow]]))
            z.append(sim.step()["zone_air_temperature"][0])
        runs.append((np.array(z), sim))
    assert np.array_equal(runs[0][0], runs[1][0])
    sim = runs[0][1]
    assert sim.prev_actions[0, 1] == sim.out[0, kl.O_FLOW] != sim.applied_actions[0, 1]
    assert abs(runs[0][0][-8:] - 23.5).max() < 0.1  # the loop holds the setpoint it was given
    for bad in (80.0, np.inf):
        with pytest.raises(PlantError, match=r"loop_setpoint: expected C within \[5, 45\]"):
            sim.set_loop_setpoint(bad)


def test_local_loop_on_rack_inlet() -> None:
    scene = site_scene(
        LIGHT_SUP, local_loop={"controlled_temperature": {"value": "rack_inlet", "unit": "point"}}
    )
    sim = fresh(scene, workload=FLAT)
    sim.set_loop_setpoint(20.4)
    for _ in range(8):
        sim.set_actions(np.array([[20.0, 0.5]]))
        m = sim.step()
    assert m["rack_inlet_temperature"][0] == pytest.approx(20.4, abs=0.02)
    assert m["zone_air_temperature"][0] == pytest.approx(24.0, abs=0.3)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"integration": {"value": "cascade", "unit": "mode"}}, r"local_loop\.integration: 'cascade' is not one"),
        ({"controlled_temperature": {"value": "supply", "unit": "point"}}, r"controlled_temperature: 'supply'"),
        ({"min_airflow_fraction": {"value": 0.9, "unit": "1"}, "max_airflow_fraction": {"value": 0.5, "unit": "1"}},
         r"min_airflow_fraction: must be <= max_airflow_fraction"),
        ({"integral_time": {"value": 0.0, "unit": "s"}}, r"integral_time: value 0 s outside"),
    ],
)  # fmt: skip
def test_bad_local_loops_name_the_field(fields: dict, match: str) -> None:
    with pytest.raises(SceneError, match=match):
        site_scene(LIGHT_SUP, local_loop=fields)


# --- the held-out variant: an env, determinism, never trained on -------------------------------------------
@pytest.mark.parametrize("variant", [LIGHT, LIGHT_SUP])
def test_env_on_the_real_site_variant_passes_check_env_and_is_deterministic(variant: str) -> None:
    from gymnasium.utils.env_checker import check_env

    import plant

    env = plant.make_env(
        "a", {"server_units": 130}, {"temperature_setpoint": 24.0}, seed=1, days=1, variant=variant
    )
    check_env(env, skip_render_check=True)
    runs = []
    for _ in range(2):
        e = plant.make_env(
            "a", {"server_units": 130}, {"temperature_setpoint": 24.0}, days=1, variant=variant
        )
        obs, _ = e.reset(seed=4)
        arng = np.random.default_rng(9)
        traj = [obs]
        for _ in range(30):
            obs, r, _, _, info = e.step(arng.uniform(-1, 1, 2).astype(np.float32))
            traj.append(np.append(obs, [r, info["zone_air_temperature"], info["rack_inlet_temperature"]]))
        runs.append(np.concatenate(traj))
    assert np.array_equal(runs[0], runs[1])


def test_real_site_variants_are_held_out_and_never_training_donors() -> None:
    from plant.bms.scenario import load_scenario
    from plant.spec import SpecError
    from plant.variants import _mix_donors, assert_not_heldout, variants

    held = {v.name for v in variants("heldout")}
    assert {LIGHT, LIGHT_SUP} <= held and not {LIGHT, LIGHT_SUP} & {v.name for v in variants("train")}
    assert get_variant(LIGHT).extrapolation and get_variant(LIGHT_SUP).scene().integration == "supervisory"
    with pytest.raises(SpecError, match="held-out"):
        assert_not_heldout([LIGHT_SUP], "training")
    donors = {name for group in _mix_donors().values() for name, _ in group}
    assert not donors & held
    zones = {z.variant for z in load_scenario("held-out-variants").zones}
    assert {LIGHT, LIGHT_SUP} <= zones
