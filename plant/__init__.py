"""SimReady data-center plant: scene files, first-principles physics and gymnasium task families (a)-(e).

Public API::

    from plant import make_env, make_vec_env, get_family, FAMILIES
    env = make_env("a", mu={"server_units": 120}, psi={"temperature_setpoint": 24.0}, seed=0)
"""

from __future__ import annotations

from typing import Any

from plant.core import DCManager, PlantError
from plant.envs import ENV_IDS, DataCenterEnv, family_doc, register_envs
from plant.rewards import RewardFn, reference_reward
from plant.scene import Scene, SceneError, load_scene
from plant.spec import FAMILIES, METRICS, FamilySpec, SpecError, Var, get_family

__all__ = [
    "ENV_IDS",
    "FAMILIES",
    "METRICS",
    "DCManager",
    "DataCenterEnv",
    "FamilySpec",
    "PlantError",
    "RewardFn",
    "Scene",
    "SceneError",
    "SpecError",
    "Var",
    "family_doc",
    "get_family",
    "load_scene",
    "make_env",
    "make_vec_env",
    "reference_reward",
]


def make_env(
    family: str,
    mu: Any = None,
    psi: Any = None,
    seed: int | None = None,
    days: float = 1.0,
    reward_fn: RewardFn | None = None,
    **kwargs: Any,
) -> DataCenterEnv:
    """One scene of `family` under (mu, psi) as a gymnasium Env (15-minute steps, `days` per episode)."""
    return DataCenterEnv(family=family, mu=mu, psi=psi, seed=seed, days=days, reward_fn=reward_fn, **kwargs)


def make_vec_env(family: str, mus: Any, psis: Any, seed: int | None = 0, **kwargs: Any):
    """Batched stable-baselines3 VecEnv (imports SB3 lazily so the plant core does not need it)."""
    from plant.vec_env import make_vec_env as _make

    return _make(family, mus, psis, seed=seed, **kwargs)


register_envs()
