"""PEARL's networks and update: the product-of-Gaussians context encoder and a small SAC (tanh-Gaussian
actor, twin Q with Polyak targets, learned entropy temperature), all conditioned on the task latent ``z``;
and a per-task replay buffer. ``offline/evaluation/pearl.py`` meta-trains and deploys it."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.nn import functional as nnf

from offline.evaluation.metarl_settings import PEARLSettings

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
RLBatch = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # obs, act, rew, next_obs


def context_rows(
    obs: np.ndarray, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray, reward_scale: float
) -> np.ndarray:
    """The encoder's input per transition, ``(s, clip(a), reward_scale * r, s')`` on the last axis."""
    r = np.asarray(rew, dtype=np.float32)[..., None] * reward_scale
    return np.concatenate([obs, np.clip(act, -1, 1), r, next_obs], axis=-1)


def mlp(n_in: int, hidden: int, n_out: int) -> torch.nn.Sequential:
    return torch.nn.Sequential(
        torch.nn.Linear(n_in, hidden),
        torch.nn.ReLU(),
        torch.nn.Linear(hidden, hidden),
        torch.nn.ReLU(),
        torch.nn.Linear(hidden, n_out),
    )


class Encoder(torch.nn.Module):
    """Per-transition Gaussian factors combined by their product: ``q(z | c)``."""

    def __init__(self, n_in: int, hidden: int, latent: int) -> None:
        super().__init__()
        self.latent = latent
        self.net = mlp(n_in, hidden, 2 * latent)

    def forward(self, c: Tensor) -> tuple[Tensor, Tensor]:
        """Context (B, C, n_in) -> posterior mean and variance (B, latent)."""
        out = self.net(c)
        m, v = out[..., : self.latent], nnf.softplus(out[..., self.latent :]).clamp_min(1e-7)
        var = 1.0 / (1.0 / v).sum(dim=-2)
        return var * (m / v).sum(dim=-2), var


class Actor(torch.nn.Module):
    """``pi(a | s, z)``: tanh-squashed Gaussian."""

    def __init__(self, n_in: int, hidden: int, act_dim: int) -> None:
        super().__init__()
        self.net = mlp(n_in, hidden, 2 * act_dim)
        self.act_dim = act_dim

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Sampled action in [-1, 1] and its log-probability (reparameterised)."""
        out = self.net(x)
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :].clamp(LOG_STD_MIN, LOG_STD_MAX)
        u = mean + torch.exp(log_std) * torch.randn_like(mean)
        a = torch.tanh(u)
        lp = (-0.5 * ((u - mean) / torch.exp(log_std)).pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        lp = lp - (2 * (math.log(2) - u - nnf.softplus(-2 * u))).sum(-1)  # tanh change of variables
        return a, lp

    def mean_action(self, x: Tensor) -> Tensor:
        return torch.tanh(self.net(x)[..., : self.act_dim])


class TwinQ(torch.nn.Module):
    def __init__(self, n_in: int, hidden: int) -> None:
        super().__init__()
        self.q1, self.q2 = mlp(n_in, hidden, 1), mlp(n_in, hidden, 1)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class Replay:
    """One training spec's transitions, stored an episode (``horizon`` steps) at a time."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, horizon: int) -> None:
        self.horizon = horizon
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.act = np.zeros((capacity, act_dim), dtype=np.float32)
        self.rew = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.size, self.pos = 0, 0

    def add(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray) -> None:
        for j in range(len(rew)):
            p = self.pos
            self.obs[p], self.act[p], self.rew[p], self.next_obs[p] = obs[j], act[j], rew[j], next_obs[j]
            self.pos = (p + 1) % len(self.rew)
            self.size = min(self.size + 1, len(self.rew))

    def sample(self, n: int, rng: np.random.Generator) -> RLBatch:
        i = rng.integers(0, self.size, size=n)
        return self.obs[i], np.clip(self.act[i], -1, 1), self.rew[i], self.next_obs[i]

    def context(self, n: int, rng: np.random.Generator, reward_scale: float) -> np.ndarray:
        """``n`` consecutive transitions of one stored episode (as a deployed zone's last ``n``), as encoder
        inputs (n, 2 * obs_dim + act_dim + 1)."""
        ep = int(rng.integers(0, self.size // self.horizon))
        start = ep * self.horizon + int(rng.integers(0, self.horizon - n + 1))
        i = np.arange(start, start + n)
        return context_rows(self.obs[i], self.act[i], self.rew[i], self.next_obs[i], reward_scale)


class PEARLAgent:
    """Encoder, actor, twin critic (+ target) and temperature, with PEARL's meta-batch update."""

    def __init__(self, obs_dim: int, act_dim: int, s: PEARLSettings, gamma: float) -> None:
        self.s, self.gamma = s, float(gamma)
        h, L = s.hidden, s.latent
        self.encoder = Encoder(2 * obs_dim + act_dim + 1, h, L)
        self.actor = Actor(obs_dim + L, h, act_dim)
        self.critic = TwinQ(obs_dim + act_dim + L, h)
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(s.alpha_init), requires_grad=True)
        self.target_entropy = -float(act_dim)
        self.opt_q = torch.optim.Adam([*self.critic.parameters(), *self.encoder.parameters()], lr=s.lr)
        self.opt_pi = torch.optim.Adam(self.actor.parameters(), lr=s.lr)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=s.lr)

    # --- inference -------------------------------------------------------------------------------------
    @torch.no_grad()
    def posterior_mean(self, c: np.ndarray) -> np.ndarray:
        return self.encoder(torch.as_tensor(c, dtype=torch.float32))[0].numpy()

    @torch.no_grad()
    def sample_posterior(self, c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        m, v = self.encoder(torch.as_tensor(c, dtype=torch.float32))
        eps = torch.as_tensor(rng.standard_normal(m.shape), dtype=torch.float32)
        return (m + v.sqrt() * eps).numpy()

    @torch.no_grad()
    def act(
        self, obs: np.ndarray, z: np.ndarray, deterministic: bool, rng: np.random.Generator | None
    ) -> np.ndarray:
        x = torch.cat(
            [torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(z, dtype=torch.float32)], -1
        )
        if deterministic or rng is None:
            return self.actor.mean_action(x).numpy()
        out = self.actor.net(x)
        ad = self.actor.act_dim
        mean, log_std = out[..., :ad], out[..., ad:].clamp(LOG_STD_MIN, LOG_STD_MAX)
        eps = torch.as_tensor(rng.standard_normal(mean.shape), dtype=torch.float32)
        return torch.tanh(mean + torch.exp(log_std) * eps).numpy()

    # --- training --------------------------------------------------------------------------------------
    def update(self, context: np.ndarray, rl: list[RLBatch]) -> dict[str, float]:
        """One update on a meta-batch: ``context`` (B, C, .) and one RL batch per task."""
        s = self.s
        o, a, r, o2 = (torch.as_tensor(np.stack(x), dtype=torch.float32) for x in zip(*rl, strict=True))
        m, v = self.encoder(torch.as_tensor(context, dtype=torch.float32))
        z = m + v.sqrt() * torch.randn_like(m)  # (B, L)
        kl = 0.5 * (v + m.pow(2) - 1.0 - v.log()).sum(-1).mean()
        zb = z[:, None, :].expand(-1, o.shape[1], -1)  # (B, N, L)
        zd = zb.detach()
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, lp2 = self.actor(torch.cat([o2, zd], -1))
            t1, t2 = self.target(torch.cat([o2, a2, zd], -1))
            y = r * s.reward_scale + self.gamma * (torch.minimum(t1, t2) - alpha * lp2)
        q1, q2 = self.critic(torch.cat([o, a, zb], -1))  # the encoder learns through the critic
        loss_q = nnf.mse_loss(q1, y) + nnf.mse_loss(q2, y)
        self.opt_q.zero_grad()
        (loss_q + s.kl_weight * kl).backward()
        self.opt_q.step()
        a_pi, lp = self.actor(torch.cat([o, zd], -1))
        p1, p2 = self.critic(torch.cat([o, a_pi, zd], -1))
        loss_pi = (alpha * lp - torch.minimum(p1, p2)).mean()
        self.opt_pi.zero_grad()
        loss_pi.backward()
        self.opt_pi.step()
        loss_alpha = -(self.log_alpha * (lp.detach() + self.target_entropy)).mean()
        self.opt_alpha.zero_grad()
        loss_alpha.backward()
        self.opt_alpha.step()
        with torch.no_grad():
            for p, pt in zip(self.critic.parameters(), self.target.parameters(), strict=True):
                pt.mul_(1 - s.tau).add_(s.tau * p)
        return {"q": loss_q.item(), "pi": loss_pi.item(), "kl": kl.item(), "alpha": alpha.item()}

    # --- persistence -----------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """numpy state dicts (picklable, torch-version independent)."""
        mods = {"encoder": self.encoder, "actor": self.actor, "critic": self.critic}
        return {k: {n: t.detach().numpy().copy() for n, t in m.state_dict().items()} for k, m in mods.items()}

    def load(self, state: dict[str, Any]) -> None:
        for k, m in {"encoder": self.encoder, "actor": self.actor, "critic": self.critic}.items():
            m.load_state_dict({n: torch.as_tensor(a) for n, a in state[k].items()})
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
