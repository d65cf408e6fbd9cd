"""One stable-baselines3 PPO training at one spec (a worker task: candidate scoring and experts).

Why PPO with these settings (see ``experts.ppo`` in ``offline/configs/default.yaml``): the issue's
feasibility study and our own measurements (docs/offline.md, "Algorithm and budget choices") found PPO with low initial action
noise (``log_std_init=-2``), a short horizon (``gamma=0.95``: the thermal response is minutes to hours, the
control step 15 minutes) and 16 batched envs reaching zero violation near the constant-action optimum,
where SAC at the same wall time was slower per sample on a CPU (one gradient step per env step) and short
PPO runs stayed noisy. Large batches (1024) keep SB3 off its SGD-bound regime (DESIGN.md section 8).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from offline.common.config import BuildConfig, ObjectiveConfig, PPOConfig, SlaConfig
from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.reward.compiler import CompiledReward
from offline.stages.simulate import MetricRow, make_vec, run_episodes, spec_row
from plant.spec import FamilySpec, get_family
from policy_artefact.architecture import MainPolicySpec


def main_spec(family: FamilySpec, hidden: Sequence[int]) -> MainPolicySpec:
    return MainPolicySpec(len(family.observations), len(family.actions), tuple(int(h) for h in hidden))


class ScoredRow(MetricRow):
    """Mean metrics of a policy's evaluation episodes, with whether they keep the SLA."""

    sla_met: bool


@dataclass(frozen=True)
class PPOTask:
    """One PPO training at one spec (a picklable worker item): reward form, budget, PPO settings, and how
    the trained policy is evaluated (episodes, SLA tolerances, objective weights)."""

    family: str
    spec: Spec
    reward_source: str
    steps: int
    n_envs: int
    ppo: PPOConfig
    seed: int
    days: float
    eval_days: float
    eval_seed: int
    sla: SlaConfig
    objective: ObjectiveConfig
    eval_episodes: int = 2
    tag: Any = None
    plants: tuple[str, ...] = ("nominal",)  # cycled over the training envs and the evaluation episodes
    initial_spread: tuple[float, float] = (-0.5, 0.5)  # C, training episodes' initial zone offset
    previous_action: bool = False  # the policy observes the last step's setpoints (EnvConfig.previous_action)
    # the policy observes the plant's identified parameters, name -> training range (EnvConfig.plant_context)
    plant_context: dict[str, tuple[float, float]] | None = None

    @classmethod
    def of(
        cls, cfg: BuildConfig, family: str, spec: Spec, source: str, steps: int, seed: int, tag: Any = None
    ) -> PPOTask:
        """A task with the build's PPO, episode, SLA and objective settings."""
        return cls(
            family=family,
            spec=spec,
            reward_source=source,
            steps=int(steps),
            n_envs=cfg.experts.n_envs,
            ppo=cfg.experts.ppo,
            seed=int(seed),
            days=float(cfg.env.days),
            eval_days=float(cfg.env.eval_days),
            eval_seed=cfg.env.eval_seed,
            sla=cfg.sla,
            objective=cfg.objective,
            tag=tag,
            plants=tuple(cfg.env.plants),
            initial_spread=(cfg.env.initial_spread[0], cfg.env.initial_spread[1]),
            previous_action=cfg.env.previous_action,
            plant_context=cfg.env.context_bounds(family),
        )


@dataclass
class PPOResult:
    """A trained policy as flat theta (main-policy layout) with its evaluation and cost."""

    tag: Any
    spec: Spec
    theta: np.ndarray
    eval: ScoredRow
    train_s: float
    eval_s: float
    steps: int
    steps_per_s: float
    seed: int
    attempts: int = 1


def train_ppo(task: PPOTask) -> PPOResult:
    """Train PPO for ``task.steps`` at ``task.spec`` with reward ``task.reward_source`` and evaluate its
    deterministic policy on held-aside seeds."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    fam = get_family(task.family).interface(task.previous_action, task.plant_context)
    spec = task.spec
    pc = task.ppo
    hidden = list(pc.net_arch)
    n_envs = task.n_envs
    reward = CompiledReward(task.reward_source, fam)
    t0 = time.perf_counter()
    venv = make_vec(
        fam,
        [spec] * n_envs,
        seed=task.seed * 1000,
        days=task.days,
        reward_fn=reward,
        plants=task.plants,
        initial_spread=task.initial_spread,
    )
    batch = min(pc.batch_size, pc.n_steps * n_envs)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=pc.n_steps,
        batch_size=batch,
        policy_kwargs={
            "log_std_init": float(pc.log_std_init),
            "net_arch": {"pi": hidden, "vf": hidden},
            "activation_fn": torch.nn.Tanh,
        },
        seed=task.seed,
        device="cpu",
        verbose=0,
        learning_rate=float(pc.learning_rate),
        n_epochs=pc.n_epochs,
        gamma=float(pc.gamma),
        gae_lambda=float(pc.gae_lambda),
        clip_range=float(pc.clip_range),
        ent_coef=float(pc.ent_coef),
    )
    model.learn(total_timesteps=task.steps)
    train_s = time.perf_counter() - t0
    venv.close()
    from offline.common.policy import sb3_actor_theta

    mspec = main_spec(fam, hidden)
    theta = sb3_actor_theta(model, mspec)
    t1 = time.perf_counter()
    n_ep = max(task.eval_episodes, len(task.plants))  # every plant scored at least once
    res, _ = run_episodes(
        fam,
        [spec] * n_ep,
        theta_policy(theta[None], np.zeros(n_ep, dtype=int), mspec),
        seed=task.eval_seed,
        days=task.eval_days,
        env_seeds=[task.eval_seed + j for j in range(n_ep)],
        plants=task.plants,
    )
    ew, ww = task.objective.energy_weight, task.objective.water_weight
    rows = [res.row(i, ew, ww) for i in range(n_ep)]
    mean = spec_row(rows)
    row = ScoredRow(**mean, sla_met=task.sla.met(mean["temperature_violation"], mean["humidity_violation"]))
    return PPOResult(
        tag=task.tag,
        spec=spec,
        theta=theta,
        eval=row,
        train_s=train_s,
        eval_s=time.perf_counter() - t1,
        steps=task.steps,
        steps_per_s=task.steps / max(train_s, 1e-9),
        seed=task.seed,
    )
