"""Gymnasium environments for the task families (a)-(e).

Every family shares `DataCenterEnv`; the per-family subclasses exist so that each registered id has a Markdown
docstring with its observation and action tables (generated from `plant.spec`, so they never drift).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from plant.core import TOTAL_METRICS, DCManager, PlantError
from plant.rewards import RewardFn, reference_reward
from plant.scene import Scene
from plant.spec import FAMILIES, FamilySpec, get_family


def _midpoint(vars_: tuple) -> dict[str, float]:
    return {v.name: 0.5 * (v.low + v.high) for v in vars_}


class DataCenterEnv(gym.Env[np.ndarray, np.ndarray]):
    """A data-center zone under one specification (mu, psi); one step is 15 minutes.

    Observations and actions are normalised float32 boxes in [-1, 1] mapped linearly to the physical bounds
    (`FamilySpec.obs_to_physical`, `FamilySpec.action_to_physical`). `info` carries every metric of
    `plant.spec.METRICS` by name, in physical units; at the end of an episode `info["episode_summary"]`
    holds time means and totals. Episodes are truncated after `days` simulated days.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium convention

    def __init__(
        self,
        family: str = "a",
        mu: Any = None,
        psi: Any = None,
        seed: int | None = None,
        days: float = 1.0,
        reward_fn: RewardFn | None = None,
        substep_seconds: float = 60.0,
        scene: Scene | str | None = None,
        start_day: int | None = None,
    ) -> None:
        self.spec_family: FamilySpec = get_family(family)
        fs = self.spec_family
        mu = _midpoint(fs.mu) if mu is None else mu
        psi = _midpoint(fs.psi) if psi is None else psi
        self.sim = DCManager(
            fs, [mu], [psi], days=days, substep_seconds=substep_seconds, scene=scene, start_day=start_day
        )
        self.reward_fn = reward_fn or reference_reward(fs)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(len(fs.observations),), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(fs.actions),), dtype=np.float32)
        self._sums: dict[str, float] = {}
        self._steps = 0
        self._return = 0.0
        self._initial_seed = seed

    @property
    def mu(self) -> dict[str, float]:
        return dict(self.sim.mu[0])

    @property
    def psi(self) -> dict[str, float]:
        return dict(self.sim.psi[0])

    def _obs(self) -> np.ndarray:
        phys = self.sim.physical_obs()[0]
        self.last_physical_obs = phys
        return self.spec_family.physical_to_obs(phys)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None and self._initial_seed is not None:
            seed, self._initial_seed = self._initial_seed, None
        super().reset(seed=seed)
        options = options or {}
        if "mu" in options:
            self.sim.set_mu(0, options["mu"])
        if "psi" in options:
            self.sim.set_psi(0, options["psi"])
        self.sim.reset_one(0, self.np_random)
        self._sums = {}
        self._steps = 0
        self._return = 0.0
        return self._obs(), {"mu": self.mu, "psi": self.psi, "start_minute": float(self.sim.minute[0])}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        fs = self.spec_family
        if a.shape[0] != len(fs.actions):
            raise PlantError(f"expected {len(fs.actions)} actions {fs.action_names}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            j = int(np.argmax(~np.isfinite(a)))
            raise PlantError(f"action {fs.action_names[j]!r} is not finite ({a[j]})")
        phys = fs.action_to_physical(a)[None, :]
        obs_before = self.sim.physical_obs()
        self.sim.set_actions(phys)
        metrics = self.sim.step()
        reward = float(
            self.reward_fn(
                {n: obs_before[:, j] for j, n in enumerate(fs.obs_names)},
                {n: phys[:, j] for j, n in enumerate(fs.action_names)},
                metrics,
                self.sim.psi_arrays,
            )[0]
        )
        if not np.isfinite(reward):
            raise PlantError(f"reward function returned a non-finite reward ({reward}) for action {a}")
        info: dict[str, Any] = {k: float(v[0]) for k, v in metrics.items()}
        self._steps += 1
        self._return += reward
        for k, v in info.items():
            self._sums[k] = self._sums.get(k, 0.0) + v
        truncated = bool(self.sim.done()[0])
        if truncated:
            info["episode_summary"] = episode_summary(self._sums, self._steps)
        return self._obs(), reward, False, truncated, info


def episode_summary(sums: dict[str, float], steps: int) -> dict[str, float]:
    """Time means of every metric plus energy/water totals, PUE and WUE over the episode."""
    out = {f"mean_{k}": v / steps for k, v in sums.items()}
    for k in TOTAL_METRICS:
        if k in sums:
            out[f"total_{k}"] = sums[k]
    it = max(sums.get("it_energy", 0.0), 1e-9)
    out["pue"] = (it + sums.get("hvac_energy", 0.0)) / it
    out["wue"] = sums.get("water", 0.0) / it
    out["steps"] = float(steps)
    return out


def _table(vars_: tuple) -> str:
    rows = ["| # | name | unit | low | high | description |", "| - | - | - | - | - | - |"]
    rows += [
        f"| {i} | `{v.name}` | {v.unit} | {v.low:g} | {v.high:g} | {v.description} |"
        for i, v in enumerate(vars_)
    ]
    return "\n".join(rows)


def family_doc(fs: FamilySpec) -> str:
    """Markdown description of a family: interface tables, envelope and objective."""
    env = ", ".join(f"`{v.name}` in [{v.low:g}, {v.high:g}] {v.unit}" for v in (*fs.mu, *fs.psi))
    return (
        f"## Family ({fs.name}): {fs.title}\n\nScene `{fs.scene}`. Objective: {fs.objective}. "
        f"Operator objective: {fs.operator_objective}\n\nEnvelope: {env}. SLA bands: {dict(fs.sla)}.\n\n"
        f"### Observation (normalised to [-1, 1] from these physical bounds)\n\n{_table(fs.observations)}\n\n"
        f"### Action (normalised to [-1, 1] from these physical bounds)\n\n{_table(fs.actions)}\n"
    )


def _make_family_class(fs: FamilySpec) -> type[DataCenterEnv]:
    def __init__(self: DataCenterEnv, **kwargs: Any) -> None:  # noqa: N807 - dynamic class
        DataCenterEnv.__init__(self, family=fs.name, **kwargs)

    cls = type(f"Family{fs.name.upper()}Env", (DataCenterEnv,), {"__init__": __init__})
    cls.__doc__ = family_doc(fs)
    return cls


FAMILY_ENVS: dict[str, type[DataCenterEnv]] = {k: _make_family_class(v) for k, v in FAMILIES.items()}
FamilyAEnv, FamilyBEnv, FamilyCEnv, FamilyDEnv, FamilyEEnv = (FAMILY_ENVS[k] for k in FAMILIES)
ENV_IDS = {k: f"DCoPilot/Family{k.upper()}-v0" for k in FAMILIES}


def register_envs() -> None:
    """Register `DCoPilot/FamilyA-v0` ... `DCoPilot/FamilyE-v0` with gymnasium (idempotent)."""
    for k, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"plant.envs:Family{k.upper()}Env", max_episode_steps=None)
