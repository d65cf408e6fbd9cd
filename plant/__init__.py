"""SimReady data-center plant: scene files, first-principles physics and gymnasium task families (a)-(e).

Public API::

    from plant import make_env, make_vec_env, get_family, FAMILIES
    env = make_env("a", mu={"server_units": 120}, psi={"temperature_setpoint": 24.0}, seed=0)
    env = make_env("a", seed=0, variant="z1-airflow-low")     # a plant variant (plant.variants())
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from plant.core import DCManager, PlantError
from plant.envs import ENV_IDS, DataCenterEnv, family_doc, register_envs
from plant.rewards import RewardFn, reference_reward
from plant.scene import Scene, SceneError, load_scene
from plant.spec import FAMILIES, METRICS, FamilySpec, SpecError, Var, get_family
from plant.variants import Variant, assert_not_heldout, get_variant, variant_scene, variants

if TYPE_CHECKING:  # stable-baselines3 is imported lazily, by make_vec_env
    from plant.vec_env import PlantVecEnv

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
    "Variant",
    "assert_not_heldout",
    "family_doc",
    "get_family",
    "get_variant",
    "load_scene",
    "make_env",
    "make_vec_env",
    "reference_reward",
    "variant_scene",
    "variants",
]


def make_env(
    family: str,
    mu: Any = None,
    psi: Any = None,
    seed: int | None = None,
    days: float = 1.0,
    reward_fn: RewardFn | None = None,
    variant: str | None = None,
    **kwargs: Any,
) -> DataCenterEnv:
    """One scene of `family` under (mu, psi) as a gymnasium Env (15-minute steps, `days` per episode).

    `variant` names a shipped plant variant (`plant.variants()`) to run instead of the family's scene.
    """
    if variant is not None:
        if kwargs.get("scene") is not None:
            raise SpecError("give a scene or a variant, not both")
        kwargs["scene"] = variant_scene(variant, family)
    return DataCenterEnv(family=family, mu=mu, psi=psi, seed=seed, days=days, reward_fn=reward_fn, **kwargs)


def make_vec_env(
    family: str | FamilySpec, mus: Any, psis: Any, seed: int | None = 0, **kwargs: Any
) -> PlantVecEnv:
    """Batched stable-baselines3 VecEnv (imports SB3 lazily so the plant core does not need it).

    `variant=<name>` (passed on to `DCManager`) runs every scene of the batch on that plant variant.
    """
    from plant.vec_env import make_vec_env as _make

    return _make(family, mus, psis, seed=seed, **kwargs)


register_envs()
