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
from typing import Any

import numpy as np

from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.reward.compiler import CompiledReward
from offline.stages.simulate import make_vec, run_episodes, sla_met
from plant.spec import get_family
from policy_artefact.architecture import MainPolicySpec


def main_spec(family, hidden) -> MainPolicySpec:
    return MainPolicySpec(len(family.observations), len(family.actions), tuple(int(h) for h in hidden))


def train_ppo(item: dict[str, Any]) -> dict[str, Any]:
    """Train PPO for ``item["steps"]`` at ``item["spec"]`` with reward ``item["reward_source"]`` and
    evaluate its deterministic policy on held-aside seeds. Returns theta (main-policy layout) and scores.

    Keys: family, spec (dict), reward_source, steps, n_envs, ppo (dict), seed, eval_days, eval_seed,
    eval_episodes, cfg (for SLA tolerances and objective weights), tag.
    """
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    fam = get_family(item["family"])
    spec = Spec.from_dict(item["spec"])
    ppo = dict(item["ppo"])
    hidden = list(ppo.pop("net_arch", [64, 64]))
    log_std_init = float(ppo.pop("log_std_init", -2.0))
    n_envs = int(item["n_envs"])
    reward = CompiledReward(item["reward_source"], fam)
    t0 = time.perf_counter()
    venv = make_vec(
        fam,
        [spec] * n_envs,
        seed=int(item["seed"]) * 1000,
        days=float(item.get("days", 1.0)),
        reward_fn=reward,
    )
    n_steps = int(ppo.pop("n_steps", 256))
    batch = int(ppo.pop("batch_size", 1024))
    batch = min(batch, n_steps * n_envs)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=batch,
        policy_kwargs={
            "log_std_init": log_std_init,
            "net_arch": {"pi": hidden, "vf": hidden},
            "activation_fn": torch.nn.Tanh,
        },
        seed=int(item["seed"]),
        device="cpu",
        verbose=0,
        **{k: int(v) if k == "n_epochs" else float(v) for k, v in ppo.items()},
    )
    model.learn(total_timesteps=int(item["steps"]))
    train_s = time.perf_counter() - t0
    venv.close()
    from offline.common.policy import sb3_actor_theta

    mspec = main_spec(fam, hidden)
    theta = sb3_actor_theta(model, mspec)
    t1 = time.perf_counter()
    n_ep = int(item.get("eval_episodes", 2))
    res, _ = run_episodes(
        fam,
        [spec] * n_ep,
        theta_policy(theta[None], np.zeros(n_ep, dtype=int), mspec),
        seed=int(item["eval_seed"]),
        days=float(item["eval_days"]),
        env_seeds=[int(item["eval_seed"]) + j for j in range(n_ep)],
    )
    cfg = item["cfg"]
    ew, ww = float(cfg["objective"]["energy_weight"]), float(cfg["objective"]["water_weight"])
    rows = [res.row(i, ew, ww) for i in range(n_ep)]
    row = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    row["max_temperature_violation"] = float(max(r["max_temperature_violation"] for r in rows))
    row["sla_met"] = sla_met(row, cfg)
    return {
        "tag": item.get("tag"),
        "spec": spec.as_dict(),
        "theta": theta,
        "eval": row,
        "train_s": train_s,
        "eval_s": time.perf_counter() - t1,
        "steps": int(item["steps"]),
        "steps_per_s": int(item["steps"]) / max(train_s, 1e-9),
        "seed": int(item["seed"]),
    }
