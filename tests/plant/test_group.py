"""PlantGroup: a batch over several plants steps each env exactly as a batch of its own plant would."""

from __future__ import annotations

import numpy as np
import pytest

from plant.core import DCManager
from plant.group import PlantGroup, spread
from plant.spec import SpecError
from plant.vec_env import PlantVecEnv

MU = {"server_units": 130.0}
PSI = {"temperature_setpoint": 24.0}


def _run(sim: DCManager | PlantGroup, seeds: list[int], steps: int, action: list[float]) -> np.ndarray:
    for i, s in enumerate(seeds):
        sim.reset_one(i, np.random.default_rng(s))
    zone = []
    for _ in range(steps):
        sim.set_actions(np.tile(action, (sim.n, 1)))
        m = sim.step()
        zone.append(m["zone_air_temperature"].copy())
    return np.array(zone)


def test_group_env_matches_its_own_plant():
    """Env i of a mixed batch follows the trajectory of the same plant, seed and action run alone."""
    plants = ["nominal", "z1-heavy", "nominal", "z1-sensors"]
    seeds = [11, 12, 13, 14]
    g = PlantGroup("a", [MU] * 4, [PSI] * 4, plants, days=1.0)
    mixed = _run(g, seeds, 40, [16.0, 0.6])
    alone_nominal = _run(DCManager("a", [MU] * 2, [PSI] * 2, days=1.0), [11, 13], 40, [16.0, 0.6])
    alone_heavy = _run(DCManager("a", [MU], [PSI], days=1.0, variant="z1-heavy"), [12], 40, [16.0, 0.6])
    np.testing.assert_array_equal(mixed[:, [0, 2]], alone_nominal)
    np.testing.assert_array_equal(mixed[:, 1], alone_heavy[:, 0])
    # the heavy zone responds more slowly: a different plant, not a copy of the nominal one
    assert np.abs(mixed[:, 1] - mixed[:, 0]).max() > 0.05
    assert g.done().shape == (4,) and not g.done().any()
    assert g.physical_obs().shape == (4, 9)
    g.set_psi(3, {"temperature_setpoint": 26.0})
    assert g.psi_arrays["temperature_setpoint"].tolist() == [24.0, 24.0, 24.0, 26.0]


def test_vec_env_over_plants_is_an_ordinary_vec_env():
    plants = spread(["nominal", "z1-light", "z1-airflow-low"], 6)
    assert plants == ["nominal", "z1-light", "z1-airflow-low"] * 2
    v = PlantVecEnv("a", [MU] * 6, [PSI] * 6, seed=1, plants=plants, info_metrics=False)
    obs = v.reset()
    assert obs.shape == (6, 9) and obs.dtype == np.float32
    for _ in range(96):
        obs, rew, done, infos = v.step(np.zeros((6, 2), dtype=np.float32))
    assert done.all() and all("terminal_observation" in i for i in infos)
    assert np.isfinite(rew).all()


def test_plant_references_are_checked():
    with pytest.raises(SpecError, match="unknown plant variant 'z1-hevy'"):
        PlantGroup("a", [MU], [PSI], ["z1-hevy"])
    with pytest.raises(SpecError, match="is for families"):
        PlantGroup("a", [MU], [PSI], ["z2-leakage"])
    with pytest.raises(SpecError, match="no such scene file"):
        PlantGroup("a", [MU], [PSI], ["missing.yaml"])
    with pytest.raises(SpecError, match="as many mu, psi and plant"):
        PlantGroup("a", [MU, MU], [PSI, PSI], ["nominal"])


def test_plant_context_observation_is_each_plant_airflow_per_kw():
    """The context input (policy_artefact.plant_context) is the plant's design airflow over its IT design
    load at the installed servers, per env, and follows a server installation."""
    from plant.group import context_bounds
    from plant.identify.parameters import mu_of_scene
    from plant.spec import get_family
    from plant.variants import variant_scene

    training = ["nominal", "z1-airflow-high", "z1-airflow-low", "z1-no-idle-floor"]
    bounds = context_bounds(get_family("a"), training)["airflow_per_it_kw"]
    # 25 kg/s over 150 servers x 1 kW at 0.65x airflow; 1.3x over 100 x 0.6 kW (no idle floor, +7 %/K)
    assert bounds[0] == pytest.approx(25.0 * 0.65 / 150.0, rel=1e-6)
    assert bounds[1] == pytest.approx(
        mu_of_scene(variant_scene("z1-no-idle-floor", "a"), 100).airflow_per_it_kw
    )
    fam = get_family("a").interface(previous_action=True, plant_context={"airflow_per_it_kw": bounds})
    assert fam.obs_names[-3:] == [
        "previous_supply_air_temperature_setpoint", "previous_airflow_fraction", "plant_airflow_per_it_kw"
    ]  # fmt: skip
    assert fam.plant_context_bounds == {"airflow_per_it_kw": bounds}
    g = PlantGroup(
        fam, [MU, MU, {"server_units": 100.0}], [PSI] * 3, ["nominal", "z1-airflow-low", "nominal"]
    )
    for i in range(g.n):
        g.reset_one(i, np.random.default_rng(i))
    ctx = g.physical_obs()[:, -1]
    assert ctx == pytest.approx([25.0 / 130.0, 25.0 * 0.65 / 130.0, 25.0 / 100.0], rel=1e-6)
    g.set_mu(0, {"server_units": 150.0})
    assert g.physical_obs()[0, -1] == pytest.approx(25.0 / 150.0)
    # the held-out plants the context must cover: inside the training range (no extrapolation)
    for v in ("z1-combined", "z1-independent"):
        for n in (100, 150):
            x = mu_of_scene(variant_scene(v, "a"), n).airflow_per_it_kw
            assert bounds[0] <= x <= bounds[1], (v, n, x)


def test_plant_context_refuses_unknown_parameters_and_empty_ranges():
    from plant.spec import get_family

    with pytest.raises(SpecError, match="expected one of"):
        get_family("a").with_plant_context({"thermal_mass": (1.0, 2.0)})
    with pytest.raises(SpecError, match="low < high"):
        get_family("a").with_plant_context({"airflow_per_it_kw": (0.2, 0.2)})
