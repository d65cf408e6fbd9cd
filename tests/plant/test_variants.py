"""Plant variants: registry and held-out split, overlay loading, the IT power model, sensors, the env API."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import plant
from plant import SpecError, assets, make_env, make_vec_env, psychro
from plant import kernel_layout as kl
from plant.bms.scenario import ScenarioError, parse_scenario
from plant.core import DCManager
from plant.scene import SceneError, apply_overlay, load_scene, parse_scene
from plant.variants import assert_not_heldout, get_variant, variants

from .test_physics import run_constant


# --- registry --------------------------------------------------------------------------------------------
def test_registry_splits_are_disjoint_and_cover_every_family() -> None:
    every, train, held = variants("all"), variants("train"), variants("heldout")
    assert 10 <= len(every) <= 20
    assert {v.name for v in train} | {v.name for v in held} == {v.name for v in every}
    assert not {v.name for v in train} & {v.name for v in held}
    assert all(v.heldout for v in held) and not any(v.heldout for v in train)
    for f in "abcde":
        assert variants("train", family=f) and variants("heldout", family=f), f
    for v in every:
        scene = v.scene()
        assert scene.params().shape == (kl.N_PARAMS,)
        assert v.description, v.name
    with pytest.raises(SpecError, match="split must be"):
        variants("test")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="shipped variants"):
        get_variant("nowhere")
    with pytest.raises(SpecError, match="held-out"):
        assert_not_heldout([held[0].name], "training")
    assert_not_heldout([v.name for v in train], "training")


def test_overlay_scales_and_replaces_base_values() -> None:
    nominal = load_scene("zone1")
    low = get_variant("z1-airflow-low").scene()
    assert low.acu["design_airflow"] == pytest.approx(0.65 * nominal.acu["design_airflow"])
    assert low.acu["design_fan_power"] == pytest.approx(0.65 * nominal.acu["design_fan_power"])
    assert low.room == nominal.room and low.rack == nominal.rack  # only the overridden group changes
    ind = get_variant("z1-independent").scene()
    per_server = ind.acu["design_airflow"] / nominal.server_units
    assert per_server == pytest.approx(0.13)  # the outside plant; nominal 0.21 kg/s per server
    assert nominal.acu["design_airflow"] / nominal.server_units == pytest.approx(0.208, abs=1e-3)
    assert ind.rack["server_idle_power"] == 0.0 and ind.rack["inlet_sensitivity"] == 0.067


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        ({"crac": {"design_airflow": {"scale": 2}}}, "overrides.crac: unknown group"),
        ({"acu": {"design_airflow": {"scale": "big"}}}, "design_airflow.scale: 'big' is not a number"),
        ({"acu": {"design_airflow": 30}}, "expected {value, unit} or {scale: factor}"),
        ({"acu": {"design_airflow": {"scale": 100.0}}}, "design_airflow: value 2500 kg/s outside the physical"),
        ({"dehumidifier": {"airflow": {"scale": 2}}}, "the base scene has no dehumidifier"),
        ({"rack": {"fan_power": {"value": 0.1, "unit": "W"}}}, "fan_power: unit 'W' is not the expected 'kW'"),
        ({"sensors": {"measurement_lag": {"value": 0.5, "unit": "steps"}}}, "whole number of control steps"),
    ],
)  # fmt: skip
def test_bad_overlay_names_the_field(overrides: dict, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        parse_scene(apply_overlay({"base": "zone1", "overrides": overrides}, "v.yaml"), "v.yaml")
    assert fragment in str(err.value)


def test_variant_file_header_is_checked(tmp_path) -> None:
    from plant.variants import _parse

    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump({"variant": {"families": ["b"], "description": "x"}, "base": "zone1"}))
    with pytest.raises(SceneError, match="'b' is not a family on scene 'zone1'"):
        _parse(p)
    p.write_text(yaml.safe_dump({"base": "zone1"}))
    with pytest.raises(SceneError, match="needs a 'variant:' header"):
        _parse(p)


def test_nominal_scenes_have_the_new_physics_off() -> None:
    for name in ("zone1", "zone2"):
        p = load_scene(name).params()
        assert p[kl.P_IT_SENS] == 0.0 and p[kl.P_SFAN_POWER] == 0.0
        assert load_scene(name).sensors == {
            "zone_temperature_noise": 0.0,
            "zone_humidity_noise": 0.0,
            "measurement_lag": 0.0,
        }
    sim = DCManager("a", [120], [24.0])
    assert sim.ideal_sensors


# --- IT power model ---------------------------------------------------------------------------------------
def test_leakage_steady_state_matches_analytic_fixed_point(flat_workload) -> None:
    """P = P0 (1 + s (T - T_ref)) feeds back through the zone: T = (m cp T_sa + P0 (1 - s T_ref) + P_fan)
    / (m cp - s P0) with no envelope and the equipment node at equilibrium."""
    scene = get_variant("z1-independent").scene()
    room = dict(scene.room, envelope_ua=0.0, outdoor_air_flow=1e-3)
    scene = type(scene)(**{**scene.__dict__, "room": room})
    h, sim = run_constant("a", [120], [24.0], [20.0, 0.8], days=2, scene=scene, workload=flat_workload)
    p = sim.params
    m = 0.8 * p[kl.P_M_CRAC]
    cp = 1.006 + 1.86 * sim.state[0, kl.S_W]
    p0 = 120 * (p[kl.P_IDLE] + 0.6 * (p[kl.P_PEAK] - p[kl.P_IDLE]))
    s, tref = p[kl.P_IT_SENS], p[kl.P_IT_TREF]
    p_fan = p[kl.P_FAN] * 0.8**3
    g = m * cp + 1e-3 * cp
    t_out = h["outdoor_dry_bulb"][-1, 0]
    ta = (m * cp * 20.0 + 1e-3 * cp * t_out + p0 * (1 - s * tref) + p_fan) / (g - s * p0)
    assert h["zone_air_temperature"][-1, 0] == pytest.approx(ta, abs=0.02)
    assert h["it_power"][-1, 0] == pytest.approx(p0 * (1 + s * (ta - tref)), rel=1e-3)
    assert h["it_power"][-1, 0] > 1.1 * p0  # 6.7 %/K at ~22.3 C: leakage is a real share of the load


@pytest.mark.parametrize("name", ["z1-independent", "z1-server-fans", "z2-fans"])
def test_it_power_and_server_fans_rise_with_zone_temperature(name: str, flat_workload) -> None:
    v = get_variant(name)
    fam = v.families[0]
    fs = plant.get_family(fam)
    acts = np.array([[t, 0.7, 0.0][: len(fs.actions)] for t in (20.0, 22.0, 24.0)])
    psi = fs.parse_psi([24.0, 55.0][: len(fs.psi)])
    h, _ = run_constant(fam, [120] * 3, [psi] * 3, acts, variant=name, workload=flat_workload)
    t = h["zone_air_temperature"][-24:].mean(axis=0)
    it = h["it_power"][-24:].mean(axis=0)
    fan = h["server_fan_power"][-24:].mean(axis=0)
    assert np.all(np.diff(t) > 1.0)
    assert np.all(np.diff(it) > 0.5)  # same utilisation, warmer inlet -> more IT power
    if get_variant(name).scene().rack["fan_power"] > 0:
        assert np.all(np.diff(fan) > 0.0) and np.all(fan > 0.0) and np.all(fan < 0.2 * it)
    else:
        assert np.all(fan == 0.0)


@pytest.mark.parametrize("name", ["z1-server-fans", "z1-independent", "z2-fans", "z1-combined"])
def test_energy_balance_closes_on_variants(name: str) -> None:
    v = get_variant(name)
    fam = v.families[0]
    fs = plant.get_family(fam)
    psi = fs.parse_psi([24.0, 55.0][: len(fs.psi)])
    h, _ = run_constant(fam, [140], [psi], [17.0, 0.8, 0.3][: len(fs.actions)], days=2, variant=name)
    stored = h["room_stored_heat"].sum()
    net = (h["room_heat_in"] - h["supply_heat_removed"] + h["envelope_heat_in"]).sum()
    assert abs(stored - net) < 0.01 * h["it_energy"].sum() * 3600.0
    # the metered IT power includes the server fans, and every kJ of it heats the room
    assert np.all(h["server_fan_power"] <= h["it_power"])


def test_leakage_variant_converges_under_substep_halving() -> None:
    means = []
    for sub in (60.0, 30.0, 15.0):
        h, _ = run_constant("a", [150], [22.0], [15.0, 0.9], substep_seconds=sub, variant="z1-independent")
        means.append(h["zone_air_temperature"].mean())
    assert abs(means[0] - means[1]) < 0.02 and abs(means[1] - means[2]) < 0.02


# --- sensors: noise and lag on what the controller sees, metrics on the truth ------------------------------
def _obs_and_truth(variant: str, seed: int, steps: int = 96) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    env = make_env("a", mu=130, psi=24.0, seed=seed, variant=variant)
    env.reset()
    seen, true, viol = [env.last_physical_obs[0]], [env.sim.out[0, kl.OUT["zone_air_temperature"]]], []
    rng = np.random.default_rng(0)
    for _ in range(steps):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        seen.append(env.last_physical_obs[0])
        true.append(info["zone_air_temperature"])
        viol.append(info["temperature_violation"])
    return np.array(seen), np.array(true), np.array(viol)


def test_sensor_noise_and_lag_reach_the_observation_only() -> None:
    seen, true, viol = _obs_and_truth("z1-sensors", seed=4)
    err = seen[1:] - true[:-1]  # one-step lag: the reading at step k is the truth of step k-1 plus noise
    assert abs(err.mean()) < 0.05
    assert 0.12 < err.std() < 0.18  # 0.15 K white noise
    assert np.abs(seen[1:] - true[1:]).mean() > np.abs(err).mean()  # lagged, not current
    sp, band = 24.0, 1.0
    np.testing.assert_allclose(viol, np.maximum(0, np.maximum(true[1:] - sp - band, sp - band - true[1:])))
    # seeded: the same seed reproduces the noise, another seed draws other noise
    again, _, _ = _obs_and_truth("z1-sensors", seed=4)
    other, _, _ = _obs_and_truth("z1-sensors", seed=5)
    np.testing.assert_array_equal(seen, again)
    assert not np.allclose(seen, other)


def test_lag_without_noise_is_exactly_one_step() -> None:
    sim = DCManager("b", [120], [24.0], variant="z2-fans")
    sim.reset_one(0, np.random.default_rng(0))
    prev = sim.out[0, [kl.OUT["zone_air_temperature"], kl.OUT["zone_relative_humidity"]]].copy()
    j_t, j_rh = (
        sim.spec.obs_names.index("zone_air_temperature"),
        sim.spec.obs_names.index("zone_relative_humidity"),
    )
    for _ in range(8):
        sim.set_actions(np.array([[15.0, 0.9, 0.5]]))
        sim.step()
        obs = sim.physical_obs()[0]
        assert obs[j_t] == prev[0] and obs[j_rh] == prev[1]
        prev = sim.out[0, [kl.OUT["zone_air_temperature"], kl.OUT["zone_relative_humidity"]]].copy()


# --- API: env, vec env, scenario --------------------------------------------------------------------------
def test_env_apis_run_on_a_variant_and_refuse_a_wrong_family() -> None:
    env = make_env("d", mu=120, psi=24.0, seed=0, variant="z1-weak-coil")
    assert env.sim.scene.acu["coil_max_contact_factor"] == 0.8
    env.reset()
    env.step(np.zeros(4, np.float32))
    venv = make_vec_env("c", [110, 140], [{"temperature_setpoint": 24, "humidity_setpoint": 55}] * 2,
                        variant="z2-heavy-humid")  # fmt: skip
    venv.reset()
    venv.step(np.zeros((2, 3), np.float32))
    assert venv.sim.scene.room["envelope_ua"] == pytest.approx(3 * load_scene("zone2").room["envelope_ua"])
    with pytest.raises(SpecError, match=r"is for families \['b', 'c'\], not 'a'"):
        make_env("a", variant="z2-heavy-humid")
    with pytest.raises(SpecError, match="not both"):
        make_env("a", variant="z1-light", scene="zone1")


def test_scenario_zone_runs_a_variant() -> None:
    doc = {
        "days": 1,
        "zones": [
            {"id": "z", "family": "a", "variant": "z1-light", "mu": {"server_units": 120},
             "psi": {"temperature_setpoint": 24}},
        ],
    }  # fmt: skip
    assert parse_scenario(doc).zones[0].variant == "z1-light"
    doc["zones"][0]["variant"] = "z2-fans"
    with pytest.raises(ScenarioError, match=r"zones\[0\]: plant variant 'z2-fans' is for families"):
        parse_scenario(doc)
    doc["zones"][0]["variant"] = "z9"
    with pytest.raises(ScenarioError, match="unknown plant variant 'z9'"):
        parse_scenario(doc)


# --- the held-out split inside the training range; documentation -----------------------------------------
@pytest.mark.parametrize("base", ["zone1", "zone2"])
def test_heldout_variants_lie_inside_the_training_range_of_mu(base: str) -> None:
    """Per base scene, every identifiable mu parameter (plant.identify) of a held-out variant lies within
    the range the nominal scene and the training variants span: transfer is interpolation, not extrapolation."""
    from plant.identify.parameters import mu_of_scene

    names = ("airflow_per_it_kw", "thermal_capacity", "inlet_sensitivity", "idle_fraction")
    train = [mu_of_scene(load_scene(base)).as_dict()]
    train += [mu_of_scene(v.scene()).as_dict() for v in variants("train") if v.base == base]
    # `extrapolation` variants (issue 24's real sites) are outside the training range on purpose
    held = [v for v in variants("heldout") if v.base == base and not v.extrapolation]
    assert held
    for v in held:
        mu = mu_of_scene(v.scene()).as_dict()
        for n in names:
            lo, hi = min(t[n] for t in train), max(t[n] for t in train)
            assert lo - 1e-9 <= mu[n] <= hi + 1e-9, (
                f"{v.name}: {n}={mu[n]:g} outside training [{lo:g}, {hi:g}]"
            )


def test_training_coils_bracket_the_heldout_weak_coil() -> None:
    """The coil's reach (the coldest supply air at 25 C return air and 14 C chilled water) of the held-out
    z1-weak-coil lies between the nominal coil's and the training z1-coil-low's, and the simulated coil
    meets that reach: a chilled-water policy trained on both interpolates rather than extrapolates."""

    def reach(scene: object) -> float:
        acu = scene.acu  # type: ignore[attr-defined]
        adp = 14.0 + acu["coil_adp_approach"]
        return 25.0 - acu["coil_max_contact_factor"] * (25.0 - adp)

    nominal = reach(load_scene("zone1"))
    low = reach(get_variant("z1-coil-low").scene())
    held = reach(get_variant("z1-weak-coil").scene())
    assert nominal == pytest.approx(16.72, abs=0.01) and low == pytest.approx(20.06, abs=0.01)
    assert nominal < held < low
    assert not get_variant("z1-coil-low").heldout
    p = get_variant("z1-coil-low").scene().params()
    t_sa, on, _, _ = assets.crac_coil(p, 25.0, 0.008, 12.0, 14.0, 101.325)
    assert on == 1.0 and t_sa == pytest.approx(low, abs=1e-9)  # a 12 C setpoint is out of its reach


def test_docs_carry_the_generated_variant_table() -> None:
    from pathlib import Path

    from plant.variants import variants_table

    docs = (Path(__file__).resolve().parents[2] / "docs" / "plant.md").read_text()
    assert variants_table() in docs, "docs/plant.md: paste the output of `python -m plant variants`"


def test_cli_lists_a_split(capsys) -> None:
    from plant.__main__ import main

    assert main(["variants", "--split", "heldout"]) == 0
    out = capsys.readouterr().out
    held = {v.name for v in variants("heldout")}
    listed = {line.split("`")[1] for line in out.splitlines() if line.startswith("| `")}
    assert listed == held and "held-out" in out and "| train |" not in out


def test_stepping_past_the_episode_names_the_scene() -> None:
    sim = DCManager("a", [120], [24.0], days=0.25)
    sim.reset_one(0, np.random.default_rng(0))
    sim.set_actions(np.array([[18.0, 0.7]]))
    for _ in range(sim.episode_steps + 2):  # the schedule holds two look-ahead steps
        sim.step()
    with pytest.raises(plant.PlantError, match=r"scene 0: its 0\.25-day episode .* is over; reset it first"):
        sim.step()


# --- mixtures of the training variants (domain randomisation) --------------------------------------------
def test_mixtures_stay_between_nominal_and_the_training_variants() -> None:
    """Every field of plant ``mix:k`` lies between its nominal value and the most extreme training variant's
    (so mixtures span the training subset), held-out variants are never donors, and ``mix:k`` is the same
    scene every time."""
    from plant.identify.parameters import mu_of_scene
    from plant.variants import MIX_PREFIX, mixture_overlay, mixture_scene, parse_mixture

    names = ("airflow_per_it_kw", "thermal_capacity", "inlet_sensitivity", "idle_fraction")
    train = [mu_of_scene(load_scene(b)).as_dict() for b in ("zone1", "zone2")]
    train += [mu_of_scene(v.scene()).as_dict() for v in variants("train")]
    held = {v.name for v in variants("heldout")}
    lo = {n: min(t[n] for t in train) for n in names}
    hi = {n: max(t[n] for t in train) for n in names}
    distinct = set()
    for k in range(16):
        overlay = mixture_overlay(k, "a")
        assert not any(h in overlay["overrides"]["building"]["name"] for h in held), k
        scene = mixture_scene(k, "a")
        mu = mu_of_scene(scene).as_dict()
        for n in names:
            assert lo[n] - 1e-9 <= mu[n] <= hi[n] + 1e-9, f"mix:{k}: {n}={mu[n]:g} outside [{lo[n]}, {hi[n]}]"
        assert scene.sensors["measurement_lag"] in (0.0, 1.0)
        assert 0.0 <= scene.sensors["zone_temperature_noise"] <= 0.15 + 1e-12
        assert np.array_equal(scene.params(), mixture_scene(k, "a").params())
        distinct.add(tuple(np.round(scene.params(), 9)))
    assert len(distinct) >= 14  # the stream really varies the plant
    assert mixture_scene(3, "c").dehumidifier is not None  # a zone-2 family keeps its own base
    assert parse_mixture(MIX_PREFIX + "7") == 7 and parse_mixture("nominal") is None
    with pytest.raises(SpecError, match="whole number"):
        parse_mixture("mix:x")


def test_a_mixture_runs_and_builds_configs_accept_it() -> None:
    from offline.common.config import EnvConfig
    from plant.group import PlantGroup

    grp = PlantGroup(
        "a", [{"server_units": 120.0}] * 2, [{"temperature_setpoint": 24.0}] * 2, ["mix:1", "nominal"]
    )
    assert len(grp.sims) == 2 and not np.array_equal(grp.sims[0].params, grp.sims[1].params)
    env = EnvConfig(days=1, eval_days=1, eval_seed=0, plants=["nominal", "mix:0", "z1-heavy"])
    assert env.plants[1] == "mix:0"
    with pytest.raises(ValueError, match="held-out"):
        EnvConfig(days=1, eval_days=1, eval_seed=0, plants=["mix:0", "z1-combined"])


def test_first_supply_reading_is_the_coil_removing_the_it_heat() -> None:
    """Before the first step the supply-air reading is what a coil removing the IT heat at the initial
    airflow delivers (zone - P_IT / (m f cp)), and the previous supply setpoint starts there."""
    m = DCManager("a", [{"server_units": 120.0}], [{"temperature_setpoint": 24.0}], days=1)
    m.reset_one(0, np.random.default_rng(3))
    out = m.out[0]
    zone, supply, p_it = (
        out[kl.OUT[k]] for k in ("zone_air_temperature", "supply_air_temperature", "it_power")
    )
    expect = zone - p_it / (m.params[kl.P_M_CRAC] * 0.65 * psychro.CP_AIR)
    assert supply == pytest.approx(expect, abs=1e-9)
    assert 3.0 < zone - supply < 8.0  # ~90 kW over 25 kg/s x 0.65: ~5.5 K, not the old fixed 10 K
    assert m.prev_actions[0][0] == pytest.approx(supply)


def test_outdoor_humidity_reading_never_exceeds_saturation() -> None:
    """The weather file's saturated (fog) hours used to read up to 100.07 %RH through the psychrometric round
    trip (24 of 289 steps from day 0), outside every artefact's [0, 100] bound, so the service fell back for
    out_of_range readings; a reading stops at 100 %RH, as an outdoor sensor's does."""
    psi = {"temperature_setpoint": 24.0, "humidity_setpoint": 55.0}
    m = DCManager("c", [{"server_units": 120.0}], [psi], days=3, start_day=0)
    m.reset_one(0, np.random.default_rng(0))
    k = m.spec.obs_names.index("outdoor_relative_humidity")
    seen = [m.physical_obs()[0, k]]
    for _ in range(m.episode_steps):
        m.set_actions(np.array([[18.0, 0.8, 0.0]]))
        m.step()
        seen.append(m.physical_obs()[0, k])
    assert max(seen) <= 100.0
    assert sum(x >= 100.0 - 1e-9 for x in seen) >= 10  # saturated hours happen: the bound is exercised
