"""Plant benchmark: single-env and batched steps/s per family, and SB3 PPO training steps/s.

Usage: .venv/bin/python scripts/bench_plant.py [--seconds 2] [--batch 64] [--ppo-steps 16384]
Runs on one core (torch and numba threads pinned to 1) and prints a table; ratios are against family a.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import torch

import plant  # noqa: F401  (registers the gym ids)
from plant import ENV_IDS, make_vec_env
from plant.spec import FAMILIES, get_family


def single_steps_per_s(family: str, seconds: float) -> float:
    env = gym.make(ENV_IDS[family], days=1.0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (1024, env.action_space.shape[0])).astype(np.float32)
    for i in range(200):  # warm-up (JIT)
        _, _, term, trunc, _ = env.step(acts[i % 1024])
        if term or trunc:
            env.reset()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(256):
            _, _, term, trunc, _ = env.step(acts[n % 1024])
            n += 1
            if term or trunc:
                env.reset()
    return n / (time.perf_counter() - t0)


def batched_steps_per_s(family: str, batch: int, seconds: float) -> float:
    fs = get_family(family)
    rng = np.random.default_rng(0)
    mus = [{"server_units": float(m)} for m in rng.uniform(100, 150, batch)]
    psis = [{v.name: float(rng.uniform(v.low, v.high)) for v in fs.psi} for _ in range(batch)]
    venv = make_vec_env(family, mus, psis, seed=0, days=1.0, info_metrics=False)
    venv.reset()
    acts = rng.uniform(-1, 1, (64, batch, len(fs.actions))).astype(np.float32)
    for i in range(20):
        venv.step(acts[i % 64])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(16):
            venv.step(acts[n % 64])
            n += 1
    return n * batch / (time.perf_counter() - t0)


def ppo_steps_per_s(family: str, steps: int) -> float:
    from stable_baselines3 import PPO

    fs = get_family(family)
    mus = [{"server_units": 100.0 + 50.0 * i / 15} for i in range(16)]
    psis = [{v.name: 0.5 * (v.low + v.high) for v in fs.psi}] * 16
    venv = make_vec_env(family, mus, psis, seed=0, days=1.0)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=1024, n_epochs=5, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=4096)  # warm-up
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=2.0, help="measurement time per figure")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--ppo-steps", type=int, default=16384)
    ap.add_argument("--families", default="".join(FAMILIES))
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, one used")
    rows = []
    for f in args.families:
        s = single_steps_per_s(f, args.seconds)
        b = batched_steps_per_s(f, args.batch, args.seconds)
        p = ppo_steps_per_s(f, args.ppo_steps)
        rows.append((f, s, b, p))
        print(f"  family {f}: single {s:,.0f}/s  batched {b:,.0f}/s  PPO {p:,.0f}/s", flush=True)
    ref = rows[0]
    print(
        f"\n| family | single env steps/s | batched ({args.batch}) env-steps/s | batch speed-up | SB3 PPO steps/s |"
    )
    print("| --- | ---: | ---: | ---: | ---: |")
    for f, s, b, p in rows:
        print(f"| {f} | {s:,.0f} | {b:,.0f} | {b / s:.1f}x | {p:,.0f} |")
    print(f"\n(ratios vs family a single-env: {', '.join(f'{f} {s / ref[1]:.2f}' for f, s, _, _ in rows)})")


if __name__ == "__main__":
    main()
