"""PEARL (Rakelly et al. 2019): a probabilistic context encoder infers a task latent ``z`` from transitions
and conditions an off-policy SAC actor-critic, meta-trained over the family's training grid with the
artefact's reward form.

Encoder: an MLP maps each transition ``(s, a, r * reward_scale, s')`` to a Gaussian factor ``N(m_i, v_i)``;
the posterior is their product (``v = 1 / sum 1/v_i``, ``m = v * sum m_i / v_i``), the prior ``N(0, I)``.
SAC (``pearl_sac``): tanh-Gaussian actor ``pi(a | s, z)``, twin ``Q(s, a, z)`` with Polyak targets and a
learned entropy temperature. As in the paper the encoder is trained by the critic's Bellman loss plus
``kl_weight * KL(q(z | c) || N(0, I))``; the actor and the targets see ``z`` detached. One replay buffer
per training spec supplies both the context and the RL batch (the paper keeps a second, recent-data buffer
for the context). Deployment (``PEARLController``): each zone's last ``context`` transitions, the reward
computed from the plant's metrics with the same reward form, give the posterior mean ``z`` every step (the
prior mean before the first transition); the actor's mean action is applied.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from offline.common.types import Spec
from offline.evaluation.base import Context, Method, cached
from offline.evaluation.metarl_common import (
    DEPLOY_PLANTS,
    Batch,
    collect,
    episode_seeds,
    gamma_of,
    reward_of,
    training_specs,
)
from offline.evaluation.metarl_settings import PEARLSettings
from offline.evaluation.pearl_sac import PEARLAgent, Replay, context_rows
from offline.reward.compiler import CompiledReward
from plant.core import DCManager
from plant.spec import FamilySpec

SEED = 7400
TRAIN_SEEDS = 4_000_000  # episode seeds of meta-training (iteration * 1000 + spec)


def transitions(b: Batch, reward_scale: float) -> np.ndarray:
    """Encoder inputs (T, n, 2 * obs_dim + act_dim + 1) of a batch."""
    return context_rows(b.obs, b.act, b.rew, b.next_obs, reward_scale)


def _rollout(
    ctx: Context,
    agent: PEARLAgent,
    reward: CompiledReward,
    specs: list[Spec],
    seeds: list[int],
    steps: int,
    z: np.ndarray | None,
    rng: np.random.Generator,
    deterministic: bool = False,
    plants: Sequence[str] | None = DEPLOY_PLANTS,
    plant_shift: int = 0,
) -> Batch:
    """Env ``i`` acts with latent ``z[i]`` (uniform random actions when ``z`` is None); ``plants`` as in
    ``collect`` (None: the training plants)."""
    n, ad = len(specs), len(ctx.fam.actions)

    def act(obs: np.ndarray, t: int) -> np.ndarray:
        if z is None:
            return rng.uniform(-1.0, 1.0, size=(n, ad)).astype(np.float32)
        return agent.act(obs, z, deterministic, rng)

    return collect(ctx, reward, specs, seeds, steps, act, plants=plants, plant_shift=plant_shift)


def meta_train(ctx: Context, s: PEARLSettings, seed: int = SEED) -> dict[str, Any]:
    """Meta-train on the grid; returns the agent's state dicts, the curve and the cost (wall s, env steps)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    reward, gamma = reward_of(ctx), gamma_of(ctx)
    grid = training_specs(ctx)
    od, ad = len(ctx.fam.observations), len(ctx.fam.actions)
    agent = PEARLAgent(od, ad, s, gamma)
    buffers = [Replay(s.iterations * s.horizon, od, ad, s.horizon) for _ in grid]
    t0, env_steps, curve = time.perf_counter(), 0, []
    for it in range(s.iterations):
        z: np.ndarray | None = None
        if it >= s.warmup_iterations:
            if it % 2 == 0:  # latent from the prior: exploration data
                z = rng.standard_normal((len(grid), s.latent)).astype(np.float32)
            else:  # latent from each spec's posterior on its own buffer
                c = np.stack([buf.context(s.context, rng, s.reward_scale) for buf in buffers])
                z = agent.sample_posterior(c, rng)
        seeds = episode_seeds(TRAIN_SEEDS + it * 1000, len(grid))
        # every spec meets every training plant in turn (plants[(j + it) % n]), as the experts' envs do
        b = _rollout(ctx, agent, reward, grid, seeds, s.horizon, z, rng, plants=None, plant_shift=it)
        env_steps += b.steps
        for j, buf in enumerate(buffers):
            buf.add(b.obs[:, j], b.act[:, j], b.rew[:, j], b.next_obs[:, j])
        losses: dict[str, float] = {}
        if it + 1 >= s.warmup_iterations:
            for _ in range(s.grad_steps):
                tasks = rng.choice(len(grid), size=min(s.meta_batch, len(grid)), replace=False)
                k = int(rng.integers(1, s.context + 1))  # deployment sees 1 .. context transitions
                c = np.stack([buffers[j].context(k, rng, s.reward_scale) for j in tasks])
                rl = [buffers[j].sample(s.batch, rng) for j in tasks]
                losses = agent.update(c, rl)
        curve.append([it, float(b.rew.sum(0).mean()), losses, round(time.perf_counter() - t0, 2)])
    return {
        "state": agent.state(),
        "train_s": time.perf_counter() - t0,
        "env_steps": env_steps,
        "grad_steps": (s.iterations - max(s.warmup_iterations - 1, 0)) * s.grad_steps,
        "curve": curve,  # [iteration, mean episode return of its rollouts, last losses, wall s]
        "settings": s.__dict__,
        "seed": seed,
    }


def load_agent(ctx: Context, s: PEARLSettings, state: dict[str, Any]) -> PEARLAgent:
    agent = PEARLAgent(len(ctx.fam.observations), len(ctx.fam.actions), s, gamma_of(ctx))
    agent.load(state)
    return agent


def context_at(ctx: Context, agent: PEARLAgent, spec: Spec, s: PEARLSettings, seed: int) -> np.ndarray:
    """``s.context`` transitions at ``spec`` collected by the actor with the prior mean latent, one episode
    of that length (episode seed ``seed``)."""
    rng = np.random.default_rng(seed)
    z = np.zeros((1, s.latent), dtype=np.float32)
    b = _rollout(ctx, agent, reward_of(ctx), [spec], [seed], s.context, z, rng, deterministic=True)
    return transitions(b, s.reward_scale)[:, 0]


def fixed_z_return(
    ctx: Context, agent: PEARLAgent, spec: Spec, z: np.ndarray, seeds: list[int], steps: int
) -> float:
    """Mean undiscounted return (the artefact's reward) of the deterministic actor with latent ``z``."""
    zz = np.repeat(np.asarray(z, dtype=np.float32).reshape(1, -1), len(seeds), axis=0)
    rng = np.random.default_rng(0)
    b = _rollout(ctx, agent, reward_of(ctx), [spec] * len(seeds), seeds, steps, zz, rng, deterministic=True)
    return float(b.rew.sum(0).mean())


class OnlineContext:
    """Each env's last ``s.context`` transitions and the posterior mean ``z`` they give (prior mean, 0,
    before the first)."""

    def __init__(self, n: int, obs_dim: int, act_dim: int, s: PEARLSettings) -> None:
        self.s = s
        self.ring = np.zeros((n, s.context, 2 * obs_dim + act_dim + 1), dtype=np.float32)
        self.count = 0

    def add(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray) -> None:
        rows = context_rows(obs, act, np.asarray(rew).reshape(-1), next_obs, self.s.reward_scale)
        self.ring[:, self.count % self.s.context] = rows
        self.count += 1

    def z(self, agent: PEARLAgent) -> np.ndarray:
        if self.count == 0:
            return np.zeros((len(self.ring), self.s.latent), dtype=np.float32)
        return agent.posterior_mean(self.ring[:, : min(self.count, self.s.context)])


def online_return(
    ctx: Context,
    agent: PEARLAgent,
    s: PEARLSettings,
    spec: Spec,
    seeds: list[int],
    steps: int,
    infer: bool = True,
) -> float:
    """Mean undiscounted return of the deployed actor at ``spec``: z inferred online from each episode's
    own last transitions (``infer``), or the prior mean throughout."""
    oc = OnlineContext(len(seeds), len(ctx.fam.observations), len(ctx.fam.actions), s)
    b = collect(
        ctx,
        reward_of(ctx),
        [spec] * len(seeds),
        seeds,
        steps,
        lambda obs, t: agent.act(obs, oc.z(agent), True, None),
        oc.add if infer else None,
        plants=DEPLOY_PLANTS,
    )
    return float(b.rew.sum(0).mean())


class PEARLController:
    """Batched deployment in ``protocol.simulate``: env ``i`` infers ``z`` from its own last transitions
    every step, the reward computed from the plant's metrics with the artefact's reward form."""

    def __init__(self, fam: FamilySpec, agent: PEARLAgent, reward: CompiledReward, s: PEARLSettings) -> None:
        self.fam, self.agent, self.reward, self.s = fam, agent, reward, s
        self.context = OnlineContext(0, len(fam.observations), len(fam.actions), s)
        self.prev: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self, sim: DCManager) -> None:
        self.context = OnlineContext(sim.n, len(self.fam.observations), len(self.fam.actions), self.s)
        self.prev = None

    def set_spec(self, i: int, spec: Spec) -> None:
        pass  # PEARL is told nothing: it infers the new spec from the transitions that follow

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        obs_n = self.fam.physical_to_obs(obs).astype(np.float32)
        if self.prev is not None:
            p_obs, p_obs_n, p_act, p_act_n = self.prev
            r = self.reward(
                {k: p_obs[:, j] for j, k in enumerate(self.fam.obs_names)},
                {k: p_act[:, j] for j, k in enumerate(self.fam.action_names)},
                sim.metrics,
                sim.psi_arrays,
            )
            self.context.add(p_obs_n, p_act_n, np.asarray(r, dtype=np.float32), obs_n)
        a_n = self.agent.act(obs_n, self.context.z(self.agent), True, None)
        phys = self.fam.action_to_physical(a_n)
        self.prev = (np.asarray(obs, dtype=np.float64), obs_n, np.asarray(phys, dtype=np.float64), a_n)
        return phys


def prepare(ctx: Context) -> Method:
    s = ctx.budget.pearl
    key = {"src": ctx.reward_source, "settings": s.__dict__, "seed": SEED, "v": 1}
    key["cfg"] = {"grid": [ctx.cfg.grid.n_mu, ctx.cfg.grid.n_psi], "env": ctx.cfg.env.model_dump()}
    meta = cached(ctx, "pearl_meta", key, lambda: meta_train(ctx, s))
    agent = load_agent(ctx, s, meta["state"])
    reward = reward_of(ctx)

    def make(specs: Sequence[Spec]) -> PEARLController:
        return PEARLController(ctx.fam, agent, reward, s)

    return Method(
        key="pearl",
        label="PEARL (inferred context)",
        make=make,
        info={
            "settings": s.__dict__,
            "seed": SEED,
            "meta_train_s": meta["train_s"],
            "meta_env_steps": meta["env_steps"],
            "meta_grad_steps": meta["grad_steps"],
            "adapt_experience_steps": s.context,  # online: the zone's last transitions, no gradient step
            "adapt_grad_steps": 0,
        },
    )
