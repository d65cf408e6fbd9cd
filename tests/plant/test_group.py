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
