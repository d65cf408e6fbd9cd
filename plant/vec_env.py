"""A stable-baselines3 `VecEnv` that steps a batch of scenes with different (mu, psi) in one kernel call."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from plant.core import DCManager, PlantError
from plant.envs import episode_summary
from plant.group import NOMINAL, PlantGroup
from plant.rewards import RewardFn, reference_reward
from plant.spec import FamilySpec, get_family


class PlantVecEnv(VecEnv):
    """Batched plant: `num_envs` scenes of one family, auto-reset at episode end (SB3 conventions).

    `plants[i]` (optional) runs env i on that plant (`plant.group`: "nominal", a variant name or a scene
    path), for training over several plants; otherwise every env runs on the family's (or `scene`'s) plant.

    `last_metrics` (dict of arrays) and `last_physical_obs` give fast access to the last step without infos.
    With `info_metrics=False` the per-env info dicts carry only what SB3 needs (terminal observation,
    truncation, episode stats), which is what training uses for speed.
    """

    def __init__(
        self,
        family: str | FamilySpec,
        mus: Sequence[Any],
        psis: Sequence[Any],
        seed: int | None = 0,
        days: float = 1.0,
        reward_fn: RewardFn | None = None,
        info_metrics: bool = True,
        plants: Sequence[str] | None = None,
        **sim_kwargs: Any,
    ) -> None:
        # a FamilySpec may carry previous-action observations (FamilySpec.with_previous_actions)
        self.fs = family if isinstance(family, FamilySpec) else get_family(family)
        self.sim: DCManager | PlantGroup
        if plants is not None and any(p != NOMINAL for p in plants):
            if "scene" in sim_kwargs or "variant" in sim_kwargs:
                raise PlantError("give plants, or a scene/variant for the whole batch, not both")
            self.sim = PlantGroup(self.fs, mus, psis, plants, days=days, **sim_kwargs)
        else:
            self.sim = DCManager(self.fs, mus, psis, days=days, **sim_kwargs)
        n = self.sim.n
        self.reward_fn = reward_fn or reference_reward(self.fs)
        self.info_metrics = info_metrics
        obs_space = spaces.Box(-1.0, 1.0, shape=(len(self.fs.observations),), dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(len(self.fs.actions),), dtype=np.float32)
        self.render_mode = None
        super().__init__(n, obs_space, act_space)
        self._act_lo = np.array([v.low for v in self.fs.actions])
        self._act_span = np.array([v.high - v.low for v in self.fs.actions])
        self._rngs = [np.random.default_rng([0 if seed is None else seed, i]) for i in range(n)]
        self._actions = np.zeros((n, len(self.fs.actions)), dtype=np.float64)
        self._ret = np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)
        self._sums: list[dict[str, float]] = [{} for _ in range(n)]
        self.last_metrics: dict[str, np.ndarray] = {}
        self.last_physical_obs = np.zeros((n, len(self.fs.observations)))

    # --- VecEnv API ---------------------------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        seeds = super().seed(seed)
        self._rngs = [np.random.default_rng([0 if s is None else s, i]) for i, s in enumerate(seeds)]
        return seeds

    def _normalise(self, phys: np.ndarray) -> np.ndarray:
        return self.fs.physical_to_obs(phys)

    def reset(self) -> np.ndarray:
        for i in range(self.num_envs):
            s = self._seeds[i]
            if s is not None:
                self._rngs[i] = np.random.default_rng([s, i])
            self.sim.reset_one(i, self._rngs[i])
        self._seeds = [None] * self.num_envs
        self._ret[:] = 0.0
        self._len[:] = 0
        self._sums = [{} for _ in range(self.num_envs)]
        self.last_physical_obs = self.sim.physical_obs()
        return self._normalise(self.last_physical_obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        a = self._actions
        if not np.all(np.isfinite(a)):
            i, j = np.argwhere(~np.isfinite(a))[0]
            raise PlantError(f"action {self.fs.action_names[j]!r} of env {i} is not finite ({a[i, j]})")
        phys = self._act_lo + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * self._act_span
        obs_before = self.last_physical_obs
        self.sim.set_actions(phys)
        metrics = self.sim.step()
        rewards = np.asarray(
            self.reward_fn(
                {n: obs_before[:, j] for j, n in enumerate(self.fs.obs_names)},
                {n: phys[:, j] for j, n in enumerate(self.fs.action_names)},
                metrics,
                self.sim.psi_arrays,
            ),
            dtype=np.float64,
        ).reshape(self.num_envs)
        if not np.all(np.isfinite(rewards)):
            raise PlantError("reward function returned non-finite rewards")
        self.last_metrics = metrics
        self._ret += rewards
        self._len += 1
        done = self.sim.done()
        phys_obs = self.sim.physical_obs()
        infos: list[dict[str, Any]] = []
        keys = list(metrics)
        cols = [metrics[k] for k in keys]
        for i in range(self.num_envs):
            info: dict[str, Any] = {}
            if self.info_metrics:
                info = {k: float(c[i]) for k, c in zip(keys, cols, strict=True)}
                s = self._sums[i]
                for k, v in info.items():
                    s[k] = s.get(k, 0.0) + v
            if done[i]:
                info["terminal_observation"] = self._normalise(phys_obs[i])
                info["TimeLimit.truncated"] = True
                info["episode"] = {"r": float(self._ret[i]), "l": int(self._len[i])}
                if self.info_metrics:
                    info["episode_summary"] = episode_summary(self._sums[i], int(self._len[i]))
                self._sums[i] = {}
                self._ret[i] = 0.0
                self._len[i] = 0
                self.sim.reset_one(i, self._rngs[i])
            infos.append(info)
        if done.any():
            phys_obs = self.sim.physical_obs()
        self.last_physical_obs = phys_obs
        return self._normalise(phys_obs), rewards.astype(np.float32), done.copy(), infos

    def close(self) -> None:
        return None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [None for _ in self._indices(indices)]
        if attr_name in ("mu", "psi"):
            return [getattr(self.sim, attr_name)[i] for i in self._indices(indices)]
        raise AttributeError(f"PlantVecEnv has no per-env attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setter = {"mu": self.sim.set_mu, "psi": self.sim.set_psi}.get(attr_name)
        if setter is None:
            raise AttributeError(f"PlantVecEnv cannot set {attr_name!r} (only mu, psi)")
        for i in self._indices(indices):
            setter(i, value)

    def env_method(self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kw: Any) -> list[Any]:
        raise AttributeError(f"PlantVecEnv has no env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]


def make_vec_env(
    family: str | FamilySpec,
    mus: Sequence[Any],
    psis: Sequence[Any],
    seed: int | None = 0,
    days: float = 1.0,
    reward_fn: RewardFn | None = None,
    info_metrics: bool = True,
    **sim_kwargs: Any,
) -> PlantVecEnv:
    """Batched SB3 VecEnv of one family; mus[i], psis[i] is scene i's specification (`plants=` per env
    plant, see `PlantVecEnv`)."""
    return PlantVecEnv(
        family, mus, psis, seed=seed, days=days, reward_fn=reward_fn, info_metrics=info_metrics, **sim_kwargs
    )
