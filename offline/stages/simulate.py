"""Batched closed-loop simulation of many (spec, seed) episodes through one vectorised plant.

Used for scoring, quality tables, the constant-action baseline search, held-out evaluation and the
trajectory pool: every env of one :func:`plant.make_vec_env` runs its own spec and its own policy, so the
cost of N specs is one vectorised plant step plus one batched policy forward per control step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypedDict, cast

import numpy as np

import plant
from offline.common.config import BaselineSearchConfig, ObjectiveConfig, SlaConfig
from offline.common.types import Spec
from plant.baselines import ConstantScore, search_constant_action
from plant.group import spread
from plant.spec import FamilySpec

Policy = Callable[[np.ndarray], np.ndarray]  # normalised obs (n, obs_dim) -> normalised action (n, act_dim)


class MetricRow(TypedDict):
    """One episode's (or a mean over episodes') metrics; ``objective`` is the build's scalar objective."""

    temperature_violation: float
    humidity_violation: float
    temperature_mae: float
    max_temperature_violation: float
    hvac_energy: float
    water: float
    it_energy: float
    pue: float
    wue: float
    objective: float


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

    def row(self, i: int, energy_weight: float, water_weight: float) -> MetricRow:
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
    plants: Sequence[str] | None = None,
    initial_spread: Sequence[float] | None = None,
) -> Any:
    """Vec env of one episode per spec; ``plants`` (cycled over the envs) picks each env's plant,
    ``initial_spread`` (C, around the setpoint) the initial zone temperatures (plant default if None)."""
    extra = {} if initial_spread is None else {"initial_spread": tuple(float(x) for x in initial_spread)}
    return plant.make_vec_env(
        family,
        mus=[s.mu_dict for s in specs],
        psis=[s.psi_dict for s in specs],
        seed=int(seed),
        days=days,
        reward_fn=reward_fn,
        info_metrics=False,
        plants=None if plants is None else spread(plants, len(specs)),
        **extra,
    )


def episode_rng(seed: int) -> np.random.Generator:
    """The episode random stream (workload, start day, sensor noise) of episode seed ``seed``, whatever
    the env's position in its batch: the same seed gives the same episode to every method."""
    return np.random.default_rng([int(seed), 7919])


def set_env_seeds(venv: Any, env_seeds: Sequence[int]) -> None:
    """Give env ``i`` the episode random stream of ``env_seeds[i]``, independent of its index.

    The plant's vec env seeds env ``i`` from ``[seed, i]``; evaluation needs the same episode for the same
    seed whatever the env's position, so this replaces the per-env generators before the first reset."""
    if len(env_seeds) != venv.num_envs:
        raise ValueError(f"need {venv.num_envs} env seeds, got {len(env_seeds)}")
    venv._rngs = [episode_rng(s) for s in env_seeds]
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
    plants: Sequence[str] | None = None,
    initial_spread: Sequence[float] | None = None,
) -> tuple[EpisodeResult, dict[str, np.ndarray] | None]:
    """One episode per entry of ``specs``. Env ``i``'s workload/weather comes from ``env_seeds[i]`` when
    given (so different policies and specs can be compared on identical episodes), else from the vec env's
    own per-index seeding of ``seed``.

    The executed action is ``clip(policy(obs) + noise, -1, 1)``; with ``record`` the states and the clean
    policy actions (the labels) are returned as ``obs`` (T, n, obs_dim) and ``action`` (T, n, act_dim);
    with ``label_policy`` the labels are its actions on the visited states instead (DAgger). ``plants``
    (cycled over the envs, see ``make_vec``) runs env ``i`` on ``plants[i % len(plants)]``.
    """
    venv = make_vec(family, specs, seed, days, plants=plants, initial_spread=initial_spread)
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


def sla_met(row: MetricRow, sla: SlaConfig) -> bool:
    return sla.met(row["temperature_violation"], row["humidity_violation"])


def constant_policy(actions: np.ndarray) -> Policy:
    actions = np.asarray(actions, dtype=np.float32)

    def f(obs: np.ndarray) -> np.ndarray:
        return actions

    return f


@dataclass(frozen=True)
class ConstantRow(ConstantScore):
    """A constant action's mean episode metrics; ``cost`` is the build's scalar objective."""

    row: MetricRow


def mean_row(rows: Sequence[MetricRow]) -> MetricRow:
    """The mean of every metric over ``rows`` (episodes of one policy at one spec)."""
    return cast(MetricRow, {k: float(np.mean([r[k] for r in rows])) for k in rows[0]})  # type: ignore[literal-required]


def spec_row(rows: Sequence[MetricRow]) -> MetricRow:
    """:func:`mean_row`, except the worst single step's violation is the maximum over ``rows``."""
    out = mean_row(rows)
    out["max_temperature_violation"] = float(max(r["max_temperature_violation"] for r in rows))
    return out


def best_constant_action(
    family: FamilySpec,
    spec: Spec,
    search: BaselineSearchConfig,
    objective: ObjectiveConfig,
    sla: SlaConfig,
    days: float,
    seed: int,
    plant: str = "nominal",
) -> tuple[np.ndarray, MetricRow]:
    """The best constant (normalised) action at ``spec`` on ``plant`` by :func:`plant.baselines.search_constant_action`
    (``search.levels`` per dimension, ``search.refine`` rounds), each candidate scored by the mean over
    ``search.episodes`` episodes of this module's runner. Best = lowest objective among SLA-meeting
    actions, else lowest violation."""
    n_ep = search.episodes
    ew, ww = objective.energy_weight, objective.water_weight

    def evaluate(grid: np.ndarray) -> list[ConstantRow]:
        acts = np.repeat(grid, n_ep, axis=0)
        res, _ = run_episodes(
            family,
            [spec] * len(acts),
            constant_policy(acts),
            seed,
            days,
            env_seeds=[seed + j for _ in range(len(grid)) for j in range(n_ep)],
            plants=[plant],
        )
        per = [res.row(i, ew, ww) for i in range(len(acts))]
        out = []
        for g in range(len(grid)):
            row = mean_row(per[g * n_ep : (g + 1) * n_ep])
            out.append(
                ConstantRow(row["temperature_violation"], row["humidity_violation"], row["objective"], row)
            )
        return out

    a, best = search_constant_action(
        len(family.actions), evaluate, lambda r: sla_met(r.row, sla), search.levels, search.refine
    )
    return a, best.row
