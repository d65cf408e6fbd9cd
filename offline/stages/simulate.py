"""Batched closed-loop simulation of many (spec, seed) episodes through one vectorised plant.

Used for scoring, quality tables, the constant-action baseline search, held-out evaluation and the
trajectory pool: every env of one :func:`plant.make_vec_env` runs its own spec and its own policy, so the
cost of N specs is one vectorised plant step plus one batched policy forward per control step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import plant
from offline.common.types import Spec
from plant.spec import FamilySpec

Policy = Callable[[np.ndarray], np.ndarray]  # normalised obs (n, obs_dim) -> normalised action (n, act_dim)


@dataclass
class EpisodeResult:
    """Per-env episode aggregates (arrays of length n_envs)."""

    temperature_violation: np.ndarray  # time mean, C
    humidity_violation: np.ndarray  # time mean, %RH
    temperature_mae: np.ndarray  # time mean |T - T_sp|, C
    max_temperature_violation: np.ndarray
    hvac_energy: np.ndarray  # kWh total
    water: np.ndarray  # L total
    it_energy: np.ndarray  # kWh total
    steps: int

    @property
    def pue(self) -> np.ndarray:
        return (self.it_energy + self.hvac_energy) / np.maximum(self.it_energy, 1e-9)

    @property
    def wue(self) -> np.ndarray:
        return self.water / np.maximum(self.it_energy, 1e-9)

    def objective(self, energy_weight: float, water_weight: float) -> np.ndarray:
        """The family's scalar objective (lower is better): weighted HVAC and water per kWh of IT energy."""
        it = np.maximum(self.it_energy, 1e-9)
        return energy_weight * self.hvac_energy / it + water_weight * self.water / it

    def row(self, i: int, energy_weight: float, water_weight: float) -> dict[str, float]:
        return {
            "temperature_violation": float(self.temperature_violation[i]),
            "humidity_violation": float(self.humidity_violation[i]),
            "temperature_mae": float(self.temperature_mae[i]),
            "max_temperature_violation": float(self.max_temperature_violation[i]),
            "hvac_energy": float(self.hvac_energy[i]),
            "water": float(self.water[i]),
            "it_energy": float(self.it_energy[i]),
            "pue": float(self.pue[i]),
            "wue": float(self.wue[i]),
            "objective": float(self.objective(energy_weight, water_weight)[i]),
        }


def make_vec(
    family: FamilySpec,
    specs: Sequence[Spec],
    seed: int,
    days: float,
    reward_fn: Any = None,
):
    return plant.make_vec_env(
        family.name,
        mus=[s.mu_dict for s in specs],
        psis=[s.psi_dict for s in specs],
        seed=int(seed),
        days=days,
        reward_fn=reward_fn,
        info_metrics=False,
    )


def set_env_seeds(venv: Any, env_seeds: Sequence[int]) -> None:
    """Give env ``i`` the episode random stream of ``env_seeds[i]``, independent of its index.

    The plant's vec env seeds env ``i`` from ``[seed, i]``; evaluation needs the same episode for the same
    seed whatever the env's position, so this replaces the per-env generators before the first reset."""
    if len(env_seeds) != venv.num_envs:
        raise ValueError(f"need {venv.num_envs} env seeds, got {len(env_seeds)}")
    venv._rngs = [np.random.default_rng([int(s), 7919]) for s in env_seeds]
    venv._seeds = [None] * venv.num_envs


def run_episodes(
    family: FamilySpec,
    specs: Sequence[Spec],
    policy: Policy,
    seed: int,
    days: float,
    noise_std: np.ndarray | float | None = None,
    record: bool = False,
    noise_seed: int = 0,
    env_seeds: Sequence[int] | None = None,
    label_policy: Policy | None = None,
) -> tuple[EpisodeResult, dict[str, np.ndarray] | None]:
    """One episode per entry of ``specs``. Env ``i``'s workload/weather comes from ``env_seeds[i]`` when
    given (so different policies and specs can be compared on identical episodes), else from the vec env's
    own per-index seeding of ``seed``.

    The executed action is ``clip(policy(obs) + noise, -1, 1)``; with ``record`` the states and the clean
    policy actions (the labels) are returned as ``obs`` (T, n, obs_dim) and ``action`` (T, n, act_dim);
    with ``label_policy`` the labels are its actions on the visited states instead (DAgger).
    """
    venv = make_vec(family, specs, seed, days)
    n = len(specs)
    if env_seeds is not None:
        set_env_seeds(venv, env_seeds)
    rng = np.random.default_rng(noise_seed)
    sigma = np.zeros(n) if noise_std is None else np.broadcast_to(np.asarray(noise_std, float), (n,))
    try:
        obs = venv.reset()
        acc = {k: np.zeros(n) for k in ("tv", "hv", "mae", "hvac", "water", "it")}
        tmax = np.zeros(n)
        obs_rec, act_rec = [], []
        steps = 0
        done_any = np.zeros(n, dtype=bool)
        while not done_any.all():
            a = np.asarray(policy(obs), dtype=np.float32)
            if record:
                obs_rec.append(np.asarray(obs, dtype=np.float32).copy())
                lab = a if label_policy is None else np.asarray(label_policy(obs), dtype=np.float32)
                act_rec.append(lab.copy())
            if sigma.any():
                a = np.clip(a + rng.normal(size=a.shape).astype(np.float32) * sigma[:, None], -1.0, 1.0)
            obs, _, dones, _ = venv.step(a)
            m = venv.last_metrics
            live = ~done_any
            acc["tv"] += np.where(live, m["temperature_violation"], 0.0)
            acc["hv"] += np.where(live, m["humidity_violation"], 0.0)
            acc["mae"] += np.where(live, np.abs(m["temperature_error"]), 0.0)
            acc["hvac"] += np.where(live, m["hvac_energy"], 0.0)
            acc["water"] += np.where(live, m["water"], 0.0)
            acc["it"] += np.where(live, m["it_energy"], 0.0)
            tmax = np.where(live, np.maximum(tmax, m["temperature_violation"]), tmax)
            steps += 1
            done_any |= np.asarray(dones, dtype=bool)
    finally:
        venv.close()
    res = EpisodeResult(
        temperature_violation=acc["tv"] / steps,
        humidity_violation=acc["hv"] / steps,
        temperature_mae=acc["mae"] / steps,
        max_temperature_violation=tmax,
        hvac_energy=acc["hvac"],
        water=acc["water"],
        it_energy=acc["it"],
        steps=steps,
    )
    rec = None
    if record:
        rec = {"obs": np.stack(obs_rec), "action": np.stack(act_rec)}
    return res, rec


def sla_met(row: Mapping[str, float], cfg: Mapping[str, Any]) -> bool:
    return row["temperature_violation"] <= float(cfg["sla"]["temperature_tolerance"]) and row[
        "humidity_violation"
    ] <= float(cfg["sla"]["humidity_tolerance"])


def constant_policy(actions: np.ndarray) -> Policy:
    actions = np.asarray(actions, dtype=np.float32)

    def f(obs: np.ndarray) -> np.ndarray:
        return actions

    return f


def best_constant_action(
    family: FamilySpec, spec: Spec, cfg: Mapping[str, Any], seed: int
) -> tuple[np.ndarray, dict[str, float]]:
    """Search the best constant (normalised) action at ``spec``: a full grid of ``levels`` per action
    dimension in one batched simulation, then ``refine`` rounds of a finer local grid around the best.
    Best = lowest objective among SLA-meeting actions, else lowest violation."""
    bs = cfg["experts"]["baseline_search"]
    levels, refine = int(bs["levels"]), int(bs["refine"])
    d = len(family.actions)
    ew, ww = float(cfg["objective"]["energy_weight"]), float(cfg["objective"]["water_weight"])
    days = float(cfg["env"]["eval_days"])
    center = np.zeros(d)
    half = 1.0
    best_a, best_row = None, None
    for r in range(refine + 1):
        lv = max(3, levels if r == 0 else 3)
        axes = [np.clip(np.linspace(c - half, c + half, lv), -1, 1) for c in center]
        grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(d, -1).T
        grid = np.unique(grid, axis=0)
        n_ep = int(bs.get("episodes", 2))
        acts = np.repeat(grid, n_ep, axis=0)
        res, _ = run_episodes(
            family,
            [spec] * len(acts),
            constant_policy(acts),
            seed,
            days,
            env_seeds=[seed + j for _ in range(len(grid)) for j in range(n_ep)],
        )
        per = [res.row(i, ew, ww) for i in range(len(acts))]
        rows = [
            {k: float(np.mean([per[g * n_ep + j][k] for j in range(n_ep)])) for k in per[0]}
            for g in range(len(grid))
        ]
        ok = [i for i, rw in enumerate(rows) if sla_met(rw, cfg)]
        if ok:
            i = min(ok, key=lambda j: rows[j]["objective"])
        else:
            i = min(
                range(len(rows)),
                key=lambda j: rows[j]["temperature_violation"] + rows[j]["humidity_violation"],
            )
        if best_row is None or _better(rows[i], best_row, cfg):
            best_a, best_row = grid[i], rows[i]
        center = best_a
        half = half / (lv - 1) if r == 0 else half / 2.0
    assert best_a is not None and best_row is not None
    return best_a, best_row


def _better(a: Mapping[str, float], b: Mapping[str, float], cfg: Mapping[str, Any]) -> bool:
    ma, mb = sla_met(a, cfg), sla_met(b, cfg)
    if ma != mb:
        return ma
    if ma:
        return a["objective"] < b["objective"]
    return (
        a["temperature_violation"] + a["humidity_violation"]
        < b["temperature_violation"] + b["humidity_violation"]
    )
