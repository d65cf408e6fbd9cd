"""Gymnasium / SB3 interface: env checker, determinism, bad input, vector env, long episodes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import plant
from plant import PlantError, SpecError, get_family, make_env, make_vec_env

FAMILIES = list(plant.FAMILIES)


def _psi(f: str, t: float = 24.0) -> dict:
    fs = get_family(f)
    return fs.parse_psi([t, 55.0][: len(fs.psi)])


@pytest.mark.parametrize("family", FAMILIES)
def test_check_env_and_registered_id(family: str) -> None:
    env = make_env(family, mu=130, psi=_psi(family), seed=0)
    check_env(env, skip_render_check=True)
    env2 = gym.make(plant.ENV_IDS[family])
    obs, _info = env2.reset(seed=3)
    assert obs.dtype == np.float32 and env2.observation_space.contains(obs)
    assert env2.action_space.dtype == np.float32
    assert "| `zone_air_temperature` | C |" in type(env2.unwrapped).__doc__


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_trajectory_other_seed_differs(family: str) -> None:
    def rollout(seed: int) -> np.ndarray:
        env = make_env(family, mu=120, psi=_psi(family))
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(40):
            obs, r, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            out.append(np.append(obs, [r, info["hvac_power"], info["water"]]))
        return np.concatenate(out)

    a, b, c = rollout(7), rollout(7), rollout(8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_info_carries_metrics_and_episode_summary() -> None:
    env = make_env("c", mu=140, psi={"temperature_setpoint": 23, "humidity_setpoint": 55}, seed=1)
    env.reset()
    for _ in range(96):
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
    assert trunc and not term
    for k in plant.METRICS:
        assert k in info, k
    s = info["episode_summary"]
    assert s["steps"] == 96
    assert s["pue"] == pytest.approx(1 + s["total_hvac_energy"] / s["total_it_energy"])
    assert info["temperature_violation"] == pytest.approx(
        max(0.0, info["zone_air_temperature"] - 24.0, 22.0 - info["zone_air_temperature"])
    )
    assert info["humidity_violation"] == pytest.approx(
        max(0.0, info["zone_relative_humidity"] - 60.0, 50.0 - info["zone_relative_humidity"])
    )


def test_forty_day_episode_continues_weather_and_workload() -> None:
    env = make_env("a", mu=120, psi=24.0, seed=0, days=40, start_day=170)
    env.reset()
    temps, wl = [], []
    trunc = False
    steps = 0
    while not trunc:
        _, _, _, trunc, info = env.step(np.array([-0.2, 0.3], np.float32))
        temps.append(info["outdoor_dry_bulb"])
        wl.append(info["it_power"])
        steps += 1
    assert steps == 40 * 96
    day_means = np.array(temps).reshape(40, 96).mean(axis=1)
    assert day_means.std() > 0.3  # weather moves from day to day
    assert len(np.unique(np.round(wl, 3))) > 1000  # workload keeps changing


def test_non_finite_action_names_the_action() -> None:
    env = make_env("d", seed=0)
    env.reset()
    with pytest.raises(PlantError, match="chilled_water_setpoint"):
        env.step(np.array([0, 0, np.nan, 0], np.float32))
    with pytest.raises(PlantError, match="expected 4 actions"):
        env.step(np.zeros(2, np.float32))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"family": "z"}, "valid families are ['a', 'b', 'c', 'd', 'e']"),
        ({"family": "a", "mu": 90}, "server_units=90 servers is outside the envelope [100, 150]"),
        ({"family": "a", "psi": 30}, "temperature_setpoint=30 C is outside the envelope [22, 27]"),
        ({"family": "c", "psi": {"temperature_setpoint": 24}}, "missing ['humidity_setpoint']"),
        ({"family": "a", "psi": {"temperature_setpoint": 24, "foo": 1}}, "unknown ['foo']"),
        ({"family": "a", "mu": float("nan")}, "must be finite"),
        ({"family": "a", "mu": "many"}, "is not a number"),
        ({"family": "a", "days": -1}, "days must be a positive number"),
    ],
)
def test_bad_spec_says_valid_range(kwargs: dict, fragment: str) -> None:
    with pytest.raises(SpecError) as err:
        make_env(**kwargs)
    assert fragment in str(err.value)


def test_vec_env_batches_different_specs() -> None:
    mus = [100, 150, 125, 140]
    psis = [22.0, 27.0, 24.5, 23.0]
    venv = make_vec_env("a", mus, psis, seed=0, days=0.25)
    obs = venv.reset()
    assert obs.shape == (4, 9) and obs.dtype == np.float32
    act = np.zeros((4, 2), np.float32)
    for _ in range(23):
        obs, _rew, done, infos = venv.step(act)
        assert not done.any()
    obs, _rew, done, infos = venv.step(act)
    assert done.all() and "terminal_observation" in infos[0] and infos[0]["TimeLimit.truncated"]
    assert infos[0]["episode"]["l"] == 24
    # the same action warms the 150-server room more than the 100-server room
    it = venv.last_metrics["it_power"]
    assert it[1] > it[0] * 1.3
    # violation follows each env's own psi
    t = venv.last_metrics["zone_air_temperature"]
    assert venv.last_metrics["temperature_violation"][1] == pytest.approx(max(0, t[1] - 28, 26 - t[1]))


def test_vec_env_reproducible_by_seed() -> None:
    def run(seed: int) -> np.ndarray:
        venv = make_vec_env("e", [110, 145], [23.0, 26.0], seed=seed)
        venv.reset()
        return np.stack([venv.step(np.full((2, 4), 0.1, np.float32))[0] for _ in range(10)])

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.allclose(run(1), run(2))


def test_sb3_ppo_trains_on_vec_env() -> None:
    from stable_baselines3 import PPO

    venv = make_vec_env("a", [120] * 4, [24.0] * 4, seed=0, info_metrics=False)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=256)
    act, _ = model.predict(venv.reset(), deterministic=True)
    assert act.shape == (4, 2)


def test_initial_spread_sets_where_episodes_start():
    """Training widens the initial zone temperature (recoveries from off-band states); the default stays."""
    from plant.core import DCManager
    from plant.spec import SpecError

    psi = {"temperature_setpoint": 24.0}
    wide = DCManager("a", [{"server_units": 120.0}] * 64, [psi] * 64, initial_spread=(-2.0, 5.0))
    narrow = DCManager("a", [{"server_units": 120.0}] * 64, [psi] * 64)
    for i in range(64):
        wide.reset_one(i, np.random.default_rng(i))
        narrow.reset_one(i, np.random.default_rng(i))
    tw = wide.physical_obs()[:, 0] - 24.0
    tn = narrow.physical_obs()[:, 0] - 24.0
    assert tn.min() >= -0.5 and tn.max() <= 0.5
    assert tw.min() >= -2.0 and tw.max() <= 5.0 and tw.max() > 3.0 and tw.min() < -1.0
    with pytest.raises(SpecError, match="initial_spread"):
        DCManager("a", [{"server_units": 120.0}], [psi], initial_spread=(3.0, 1.0))


def test_previous_action_observations_report_the_applied_setpoints():
    """With previous-action inputs the observation carries the setpoints in force during the last step:
    the clipped applied action, and at reset the contract's initial rule (supply = supply-air reading)."""
    from plant.vec_env import PlantVecEnv

    fam = get_family("a").with_previous_actions()
    assert fam.with_previous_actions() is fam
    assert fam.obs_names[-2:] == ["previous_supply_air_temperature_setpoint", "previous_airflow_fraction"]
    assert fam.previous_action_names == fam.obs_names[-2:]
    v = PlantVecEnv(fam, [{"server_units": 125.0}] * 2, [{"temperature_setpoint": 24.0}] * 2, seed=3)
    assert v.observation_space.shape == (11,)
    phys = fam.obs_to_physical(v.reset())
    np.testing.assert_allclose(phys[:, -2], phys[:, 1], atol=1e-5)  # = supply-air reading
    np.testing.assert_allclose(phys[:, -1], 0.65, atol=1e-6)  # mid-range airflow
    obs, *_ = v.step(np.array([[0.25, -0.5], [2.0, -3.0]], dtype=np.float32))  # 2nd row out of range
    phys = fam.obs_to_physical(obs)
    np.testing.assert_allclose(phys[:, -2:], [[22.0, 0.475], [28.0, 0.3]], atol=1e-5)
    assert get_family("a").obs_names == fam.obs_names[:-2]  # the plain interface is unchanged


def test_site_family_ids_have_their_base_family_interface():
    assert get_family("a@site-x") is get_family("a")
    with pytest.raises(SpecError, match="unknown family 'q@site-x'"):
        get_family("q@site-x")
