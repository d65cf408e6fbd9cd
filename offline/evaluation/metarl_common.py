"""Shared pieces of the meta-RL baselines: the task distribution (the build's training grid), batched rollouts
of many specs through one vectorised plant with the artefact's reward form, and discounted returns."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from offline.common.types import Spec, make_grid
from offline.evaluation.base import Context
from offline.reward.compiler import CompiledReward
from offline.stages.simulate import make_vec, set_env_seeds
from plant.core import STEPS_PER_DAY

DEPLOY_PLANTS = ("nominal",)  # where adaptation experience and deployed returns come from (the protocol's)
# obs_n (n, obs_dim), step t -> raw action (n, act_dim); the plant applies clip(raw, -1, 1)
ActFn = Callable[[np.ndarray, int], np.ndarray]
# called after every step with (obs, raw action, reward, next obs), each (n, ...)
ObserveFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


@dataclass
class Batch:
    """Transitions of ``n`` envs over ``T`` steps: normalised obs, raw (unclipped) actions, rewards."""

    obs: np.ndarray  # (T, n, obs_dim)
    act: np.ndarray  # (T, n, act_dim)
    rew: np.ndarray  # (T, n)
    next_obs: np.ndarray  # (T, n, obs_dim)

    @property
    def steps(self) -> int:
        return int(self.rew.size)


def training_specs(ctx: Context) -> list[Spec]:
    """The experts' (mu, psi) training distribution: the build's grid."""
    return make_grid(ctx.fam, ctx.cfg.grid.n_mu, ctx.cfg.grid.n_psi)


def reward_of(ctx: Context) -> CompiledReward:
    """The artefact's selected reward form (the experts' reward)."""
    if not ctx.reward_source:
        raise RuntimeError(f"family {ctx.fam.name}: the build has not selected its reward form yet")
    return CompiledReward(ctx.reward_source, ctx.fam)


def gamma_of(ctx: Context) -> float:
    """The experts' discount (the build's PPO gamma)."""
    return float(ctx.cfg.experts.ppo.gamma)


def collect(
    ctx: Context,
    reward: CompiledReward,
    specs: Sequence[Spec],
    seeds: Sequence[int],
    steps: int,
    act: ActFn,
    observe: ObserveFn | None = None,
    plants: Sequence[str] | None = None,
    plant_shift: int = 0,
) -> Batch:
    """One ``steps``-long episode per ``(specs[i], seeds[i])`` with the build's initial spread; env ``i``'s
    workload/weather comes from ``seeds[i]`` whatever its position and its plant is
    ``plants[(i + plant_shift) % len(plants)]`` (default: the build's training plants; a deployment runs on
    ``DEPLOY_PLANTS``, the protocol's nominal plant). ``observe`` sees each step's transitions as they
    happen (online context inference)."""
    names = tuple(ctx.cfg.env.plants) if plants is None else tuple(plants)
    k = plant_shift % len(names)
    venv = make_vec(
        ctx.fam,
        specs,
        seed=0,
        days=steps / STEPS_PER_DAY,
        reward_fn=reward,
        plants=names[k:] + names[:k],
        initial_spread=tuple(ctx.cfg.env.initial_spread),
    )
    set_env_seeds(venv, [int(s) for s in seeds])
    obs = np.asarray(venv.reset(), dtype=np.float32)
    o, a, r, o2 = [], [], [], []
    for t in range(steps):
        raw = np.asarray(act(obs, t), dtype=np.float32)
        nxt, rew, dones, infos = venv.step(np.clip(raw, -1.0, 1.0))
        nxt = np.asarray(nxt, dtype=np.float32)
        if dones.any():  # the last step: the true next state is the terminal observation
            nxt = nxt.copy()
            for i in np.flatnonzero(dones):
                nxt[i] = infos[i]["terminal_observation"]
        rew = np.asarray(rew, dtype=np.float32)
        if observe is not None:
            observe(obs, raw, rew, nxt)
        o.append(obs)
        a.append(raw)
        r.append(rew)
        o2.append(nxt)
        obs = nxt
    venv.close()
    return Batch(np.stack(o), np.stack(a), np.stack(r), np.stack(o2))


def discounted_returns(rew: np.ndarray, gamma: float) -> np.ndarray:
    """Reward-to-go along axis 0 of ``rew`` (T, ...)."""
    out = np.zeros_like(rew, dtype=np.float64)
    acc = np.zeros(rew.shape[1:])
    for t in range(rew.shape[0] - 1, -1, -1):
        acc = rew[t] + gamma * acc
        out[t] = acc
    return out


def episode_seeds(base: int, n: int) -> list[int]:
    """``n`` episode seeds from ``base`` (each phase of training and adaptation uses its own range)."""
    return [int(base) + j for j in range(n)]
