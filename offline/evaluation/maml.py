"""MAML (Finn et al. 2017): one main-policy initialisation meta-trained over the family's training grid so
that a few policy-gradient steps on experience from a new spec adapt it to that spec.

The policy is the experts' main policy (``Context.mspec()``: tanh MLP, linear mean, state-independent
log-std), so a meta-policy or an adapted one is a flat ``theta`` run like an expert. The main policy does
not observe the SLA setpoint, so at an unseen spec only the adaptation can tell it where the band is.

Inner loss: an importance-weighted policy gradient on the spec's rollouts (``-mean(ratio * A)``, whose
gradient at the sampling policy is REINFORCE's), ``A`` the discounted reward-to-go less its mean over the
spec's episodes at the same step, normalised. The inner loop is ``torch.func.grad`` inside ``torch.func.vmap``
over the tasks of an iteration; the outer loss (a clipped surrogate on rollouts of each adapted policy) is
differentiated through the inner steps (second order), or with the inner gradient detached when
``first_order``. The outer gradient ignores the dependence of the inner rollouts' distribution on theta,
as the original MAML does. Deployment: ``episodes`` x ``horizon`` steps of stochastic rollouts at the new
spec (seeds disjoint from every evaluation seed), ``inner_steps`` gradient steps, then the adapted mean
policy, deterministic like every other method.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.func import functional_call, grad, vmap

from offline.common.types import Spec
from offline.evaluation.base import Context, Method, ThetaController, cached
from offline.evaluation.metarl_common import (
    DEPLOY_PLANTS,
    Batch,
    collect,
    discounted_returns,
    episode_seeds,
    gamma_of,
    reward_of,
    training_specs,
)
from offline.evaluation.metarl_settings import MAMLSettings
from offline.reward.compiler import CompiledReward
from policy_artefact.architecture import MainPolicySpec

SEED = 7300
TRAIN_SEEDS = 3_000_000  # episode seeds of meta-training (iteration * 1000 + ...)
ADAPT_SEEDS = 5_000_000  # episode seeds of the adaptation experience at a spec
Params = dict[str, Tensor]
Data = dict[str, Tensor]  # obs (N, od), act (N, ad), adv (N,), logp (N,): one task's (or (B, N, ...))


class MainPolicy(torch.nn.Module):
    """The main policy as a torch module, parameter names as in the flat theta layout."""

    def __init__(self, mspec: MainPolicySpec, log_std_init: float, seed: int) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        sizes = [mspec.obs_dim, *mspec.hidden]
        self.mspec = mspec
        for i, (a, b) in enumerate(itertools.pairwise(sizes)):
            self.register_parameter(f"l{i}_weight", _orthogonal(b, a, math.sqrt(2.0), g))
            self.register_parameter(f"l{i}_bias", torch.nn.Parameter(torch.zeros(b)))
        self.mu_weight = _orthogonal(mspec.act_dim, sizes[-1], 0.01, g)
        self.mu_bias = torch.nn.Parameter(torch.zeros(mspec.act_dim))
        self.log_std = torch.nn.Parameter(torch.full((mspec.act_dim,), float(log_std_init)))

    def forward(self, obs: Tensor) -> Tensor:
        x = obs
        for i in range(self.mspec.n_hidden_layers):
            x = torch.tanh(x @ getattr(self, f"l{i}_weight").T + getattr(self, f"l{i}_bias"))
        return x @ self.mu_weight.T + self.mu_bias


def _orthogonal(rows: int, cols: int, gain: float, g: torch.Generator) -> torch.nn.Parameter:
    q, r = torch.linalg.qr(torch.randn(max(rows, cols), min(rows, cols), generator=g))
    q = q * torch.sign(torch.diagonal(r))
    w = q if rows >= cols else q.T
    return torch.nn.Parameter(gain * w[:rows, :cols].contiguous())


def to_theta(p: Params, mspec: MainPolicySpec) -> np.ndarray:
    """Flat float32 theta in ``mspec``'s layout."""
    return np.concatenate(
        [p[name.replace(".", "_")].detach().cpu().numpy().reshape(-1) for name, _ in mspec.param_layout()]
    ).astype(np.float32)


def from_theta(theta: np.ndarray, mspec: MainPolicySpec) -> Params:
    """Parameters of :class:`MainPolicy` from a flat theta."""
    t = torch.as_tensor(np.asarray(theta, dtype=np.float32))
    return {n.replace(".", "_"): t[a:b].reshape(shape).clone() for n, a, b, shape in mspec.param_slices()}


def stack_thetas(thetas: np.ndarray, mspec: MainPolicySpec) -> Params:
    """(K, P) thetas -> parameters with a leading K axis (for ``vmap``)."""
    params = [from_theta(t, mspec) for t in thetas]
    return {k: torch.stack([p[k] for p in params]) for k in params[0]}


def log_prob(policy: MainPolicy, p: Params, obs: Tensor, act: Tensor) -> Tensor:
    """Gaussian log-density of raw actions ``act`` under ``policy`` with parameters ``p``."""
    out: Tensor = functional_call(policy, p, (obs,))
    z = (act - out) * torch.exp(-p["log_std"])
    return (-0.5 * z.pow(2) - p["log_std"] - 0.5 * math.log(2 * math.pi)).sum(-1)


class MAML:
    """The inner adaptation and the outer objective, functional in the parameters."""

    def __init__(self, policy: MainPolicy, s: MAMLSettings) -> None:
        self.policy, self.s = policy, s

    def log_prob(self, p: Params, obs: Tensor, act: Tensor) -> Tensor:
        return log_prob(self.policy, p, obs, act)

    def inner_loss(self, p: Params, d: Data) -> Tensor:
        ratio = torch.exp(self.log_prob(p, d["obs"], d["act"]) - d["logp"])
        return -(ratio * d["adv"]).mean()

    def adapt(self, p: Params, d: Data) -> Params:
        """``inner_steps`` gradient steps of the inner loss on one task's data."""
        for _ in range(self.s.inner_steps):
            g = grad(self.inner_loss)(p, d)
            if self.s.first_order:
                g = {k: v.detach() for k, v in g.items()}
            p = {k: p[k] - self.s.inner_lr * g[k] for k in p}
        return p

    def outer_loss(self, p: Params, tr: Data, val: Data) -> Tensor:
        q = self.adapt(p, tr)
        ratio = torch.exp(self.log_prob(q, val["obs"], val["act"]) - val["logp"])
        c = self.s.clip
        return -torch.minimum(ratio * val["adv"], ratio.clamp(1 - c, 1 + c) * val["adv"]).mean()

    def batched_adapt(self, p: Params, tr: Data) -> Params:
        return vmap(self.adapt, in_dims=(None, 0))(p, tr)

    def meta_loss(self, p: Params, tr: Data, val: Data) -> Tensor:
        return vmap(self.outer_loss, in_dims=(None, 0, 0))(p, tr, val).mean()


def rollout(
    ctx: Context,
    reward: CompiledReward,
    specs: list[Spec],
    seeds: list[int],
    thetas: np.ndarray,
    steps: int,
    noise_seed: int,
    stochastic: bool = True,
    plants: Sequence[str] | None = DEPLOY_PLANTS,
    plant_shift: int = 0,
) -> Batch:
    """Env ``i`` runs policy ``thetas[i]`` (Gaussian with its own log-std, or its mean); ``plants`` as in
    ``collect`` (None: the training plants)."""
    mspec = ctx.mspec()
    rng = np.random.default_rng(noise_seed)
    stacked = stack_thetas(thetas, mspec)
    pol = MainPolicy(mspec, 0.0, 0)
    std = torch.exp(stacked["log_std"]).numpy()

    def act(obs: np.ndarray, t: int) -> np.ndarray:
        with torch.no_grad():
            m = vmap(lambda p, o: functional_call(pol, p, (o,)))(stacked, torch.as_tensor(obs)).numpy()
        if not stochastic:
            return m
        return m + std * rng.standard_normal(m.shape).astype(np.float32)

    return collect(ctx, reward, specs, seeds, steps, act, plants=plants, plant_shift=plant_shift)


def task_data(b: Batch, thetas: np.ndarray, mspec: MainPolicySpec, tasks: int, gamma: float) -> Data:
    """Stack one task's ``K`` episodes (envs ``k * tasks + j`` of task ``j``) as (tasks, T * K, ...)."""
    T, n = b.rew.shape
    K = n // tasks
    ret = discounted_returns(b.rew, gamma).reshape(T, K, tasks)
    adv = ret - ret.mean(axis=1, keepdims=True)
    adv = (adv / (adv.reshape(-1, tasks).std(axis=0) + 1e-6)).reshape(T, n)
    pol = MainPolicy(mspec, 0.0, 0)
    stacked = stack_thetas(thetas, mspec)
    obs, act = torch.as_tensor(b.obs), torch.as_tensor(b.act)  # (T, n, .)
    with torch.no_grad():  # the sampling policy's log-density of each action (the ratios' denominator)
        lp = vmap(lambda p, o, a: log_prob(pol, p, o, a), in_dims=(0, 1, 1), out_dims=1)(stacked, obs, act)

    def per_task(x: Tensor) -> Tensor:  # (T, n, ...) -> (tasks, T * K, ...)
        x = x.reshape(T, K, tasks, *x.shape[2:]).movedim(2, 0)
        return x.reshape(tasks, T * K, *x.shape[3:])

    return {
        "obs": per_task(obs),
        "act": per_task(act),
        "adv": per_task(torch.as_tensor(adv, dtype=torch.float32)),
        "logp": per_task(lp),
    }


def meta_train(ctx: Context, s: MAMLSettings, seed: int = SEED) -> dict[str, Any]:
    """Meta-train on the grid; returns the meta theta, the curve (mean return before and after adaptation
    per iteration) and the cost (wall s, env steps)."""
    torch.manual_seed(seed)
    mspec = ctx.mspec()
    reward, gamma = reward_of(ctx), gamma_of(ctx)
    grid = training_specs(ctx)
    rng = np.random.default_rng(seed)
    policy = MainPolicy(mspec, s.log_std_init, seed)
    maml = MAML(policy, s)
    opt = torch.optim.Adam(policy.parameters(), lr=s.outer_lr)
    t0, env_steps, curve = time.perf_counter(), 0, []
    for it in range(s.iterations):
        tasks = [grid[j] for j in rng.choice(len(grid), size=min(s.tasks, len(grid)), replace=False)]
        nt = len(tasks)
        specs = [t for _ in range(s.episodes) for t in tasks]  # env k * nt + j: task j, episode k
        base = TRAIN_SEEDS + it * 1000
        p = {k: v.detach() for k, v in policy.named_parameters()}
        theta = to_theta(p, mspec)
        th = np.repeat(theta[None], len(specs), axis=0)
        seeds_tr = episode_seeds(base, len(specs))
        b_tr = rollout(ctx, reward, specs, seeds_tr, th, s.horizon, seed + it, plants=None, plant_shift=it)
        tr = task_data(b_tr, th, mspec, nt, gamma)
        with torch.no_grad():
            adapted = maml.batched_adapt(p, tr)
        th_val = np.stack([to_theta({k: v[j] for k, v in adapted.items()}, mspec) for j in range(nt)])
        th_val = np.tile(th_val, (s.episodes, 1))
        seeds_val = episode_seeds(base + 500, len(specs))
        b_val = rollout(
            ctx, reward, specs, seeds_val, th_val, s.horizon, seed + 10**6 + it, plants=None, plant_shift=it
        )
        val = task_data(b_val, th_val, mspec, nt, gamma)
        env_steps += b_tr.steps + b_val.steps
        for _ in range(s.outer_epochs):
            opt.zero_grad()
            loss = maml.meta_loss(dict(policy.named_parameters()), tr, val)
            loss.backward()
            opt.step()
        curve.append(
            [
                it,
                float(b_tr.rew.sum(0).mean()),
                float(b_val.rew.sum(0).mean()),
                round(time.perf_counter() - t0, 2),
            ]
        )
    p = {k: v.detach() for k, v in policy.named_parameters()}
    return {
        "theta": to_theta(p, mspec),
        "train_s": time.perf_counter() - t0,
        "env_steps": env_steps,
        "curve": curve,  # [iteration, mean return before adaptation, after, wall s]
        "settings": s.__dict__,
        "seed": seed,
    }


def adapt_to(
    ctx: Context,
    theta: np.ndarray,
    spec: Spec,
    s: MAMLSettings,
    seed: int,
    plants: Sequence[str] = DEPLOY_PLANTS,
) -> dict[str, Any]:
    """Adapt ``theta`` at ``spec``: ``episodes`` x ``horizon`` steps of experience there (episode seeds
    ``ADAPT_SEEDS + seed * 100 + k``) on ``plants`` (the site it will serve), ``inner_steps`` gradient
    steps. Returns the adapted theta and cost."""
    t0 = time.perf_counter()
    mspec = ctx.mspec()
    th = np.repeat(np.asarray(theta, dtype=np.float32)[None], s.episodes, axis=0)
    seeds = episode_seeds(ADAPT_SEEDS + seed * 100, s.episodes)
    b = rollout(
        ctx, reward_of(ctx), [spec] * s.episodes, seeds, th, s.horizon, ADAPT_SEEDS + seed, plants=plants
    )
    d = {k: v[0] for k, v in task_data(b, th, mspec, 1, gamma_of(ctx)).items()}
    maml = MAML(MainPolicy(mspec, 0.0, 0), s)
    with torch.no_grad():
        q = maml.adapt(from_theta(theta, mspec), d)
    return {
        "theta": to_theta(q, mspec),
        "experience_steps": b.steps,
        "grad_steps": s.inner_steps,
        "adapt_s": time.perf_counter() - t0,
        "experience_return": float(b.rew.sum(0).mean()),
    }


def episode_return(ctx: Context, theta: np.ndarray, spec: Spec, seeds: list[int], steps: int) -> float:
    """Mean undiscounted return (the artefact's reward) of the deterministic policy ``theta`` at ``spec``."""
    th = np.repeat(np.asarray(theta, dtype=np.float32)[None], len(seeds), axis=0)
    b = rollout(ctx, reward_of(ctx), [spec] * len(seeds), seeds, th, steps, 0, stochastic=False)
    return float(b.rew.sum(0).mean())


def _meta(ctx: Context) -> tuple[dict[str, Any], dict[str, Any]]:
    """The meta-trained initialisation (cached) and its cache key."""
    s = ctx.budget.maml
    key = {"src": ctx.reward_source, "settings": s.__dict__, "seed": SEED, "mspec": str(ctx.mspec()), "v": 1}
    key["cfg"] = {"grid": [ctx.cfg.grid.n_mu, ctx.cfg.grid.n_psi], "env": ctx.cfg.env.model_dump()}
    return cached(ctx, "maml_meta", key, lambda: meta_train(ctx, s)), key


def _method(
    ctx: Context,
    meta: dict[str, Any],
    table: dict[str, np.ndarray],
    adapted: list[dict[str, Any]],
    plants: Sequence[str],
) -> Method:
    """The deployed method: ``table``'s adapted policies, and any other spec adapted on ``plants`` when
    it is first set (Fig. 10's installations, the transfer table's specs)."""
    s, theta = ctx.budget.maml, meta["theta"]

    def thetas_for(ss: Sequence[Spec]) -> np.ndarray:
        for sp in ss:
            if sp.key() not in table:
                seed = 1000 + int(hashlib.sha256(sp.key().encode()).hexdigest()[:6], 16)
                table[sp.key()] = adapt_to(ctx, theta, sp, s, seed, plants)["theta"]
        return np.stack([table[sp.key()] for sp in ss])

    return Method(
        key="maml",
        label="MAML (adapted)",
        make=lambda env_specs: ThetaController(ctx.fam, ctx.mspec(), env_specs, thetas_for),
        info={
            "settings": s.__dict__,
            "seed": SEED,
            "meta_train_s": meta["train_s"],
            "meta_env_steps": meta["env_steps"],
            "adapt_experience_steps": adapted[0]["experience_steps"] if adapted else 0,
            "adapt_grad_steps": s.inner_steps,
            "adapt_s_mean": float(np.mean([a["adapt_s"] for a in adapted])) if adapted else 0.0,
            "curve": meta["curve"],
        },
        zero_shot=False,
    )


def prepare(ctx: Context) -> Method:
    """MAML on the protocol: meta-trained (cached), adapted at each held-out spec on the nominal plant."""
    s = ctx.budget.maml
    meta, key = _meta(ctx)
    specs = ctx.specs
    akey = {**key, "specs": [sp.key() for sp in specs]}
    adapted = cached(
        ctx,
        "maml_adapt",
        akey,
        lambda: [adapt_to(ctx, meta["theta"], sp, s, j) for j, sp in enumerate(specs)],
    )
    table = {sp.key(): a["theta"] for sp, a in zip(specs, adapted, strict=True)}
    return _method(ctx, meta, table, adapted, DEPLOY_PLANTS)


def on_plant(ctx: Context, plant: str) -> Method:
    """MAML deployed on ``plant`` (a variant): every spec adapted on experience collected there, as a site
    would adapt it (the transfer table)."""
    meta, _ = _meta(ctx)
    return _method(ctx, meta, {}, [], (plant,))
