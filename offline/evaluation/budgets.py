"""Evaluation budgets: ``quick`` (minutes, tests and a first look) and ``full`` (all families in about an hour
on the 2-core machine). Every number here is written to ``results/budget.json`` with the results."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from offline.evaluation.metarl_settings import MAMLSettings, PEARLSettings
from plant.spec import FAMILIES


@dataclass(frozen=True)
class Budget:
    name: str
    # protocol
    n_fixed_specs: int = 8  # taken from heldout.yaml
    n_random_specs: int = 12  # seeded draws (protocol.RANDOM_SEED)
    seeds: tuple[int, ...] = (0, 1, 2)  # workload/weather seeds per spec
    days: float = 3.0  # episode length
    # PID tuning (grid search at the nominal spec)
    pid_kp: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    pid_ki: tuple[float, ...] = (0.05, 0.15, 0.3, 0.6)
    pid_offset: tuple[float, ...] = (0.0, 0.3, 0.6, 0.8)
    pid_airflow: tuple[float, ...] = (0.4, 0.5, 0.6, 0.7, 0.85, 1.0)
    pid_chw: tuple[float, ...] = (8.0, 12.0, 16.0)
    pid_tower: tuple[float, ...] = (0.3, 0.6, 1.0)
    pid_tune_seeds: tuple[int, ...] = (100, 101)
    pid_tune_days: float = 2.0
    # DRL baselines (PPO as in the offline pipeline)
    fixed_drl_steps: int = 300_000  # = the fast build's expert steps
    oracle_specs: int = 8  # held-out specs that get their own expert (the first ones)
    oracle_steps: int = 150_000  # half the fast build's expert steps (time)
    # model-based optimum
    mpc_horizon: int = 16  # steps (15 min each)
    mpc_block: int = 16  # steps per action block of a plan (16: one constant action over the horizon)
    mpc_replan: int = 4  # the plan is re-optimised every this many steps
    mpc_samples: int = 48
    mpc_iters: int = 4
    mpc_elites: int = 6
    mpc_specs: int = 20  # held-out specs evaluated by MPC (the first ones)
    # reward-form ablations (reduced offline builds)
    evo_iterations: int = 3
    evo_candidates: int = 3
    evo_steps: int = 8_192
    small_grid: tuple[int, int] = (3, 3)
    small_expert_steps: int = 30_000
    small_val_specs: int = 2
    small_epochs: int = 120
    small_dagger_rounds: int = 1
    piecewise_candidates: int = 3
    small_build_families: tuple[str, ...] = tuple(FAMILIES)  # equal-budget unified build
    piecewise_families: tuple[str, ...] = tuple(FAMILIES)
    fig11_seeds: tuple[int, ...] = (0, 1, 2)
    fig11_families: tuple[str, ...] = ("a",)
    # meta-RL baselines (offline/evaluation/metarl_settings.py says what each setting means)
    maml: MAMLSettings = field(default_factory=MAMLSettings)
    pearl: PEARLSettings = field(default_factory=PEARLSettings)
    # figures
    fig7_points: int = 11
    fig7_seeds: tuple[int, ...] = (0, 1)
    fig7_days: float = 2.0
    fig8_days: float = 40.0
    fig8_window_days: float = 3.0
    fig8_steps: int = 150_000
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


FULL = Budget(name="full")

QUICK = Budget(
    name="quick",
    n_fixed_specs=3,
    n_random_specs=1,
    seeds=(0,),
    days=1.0,
    pid_kp=(1.0, 2.0, 4.0),
    pid_ki=(0.1, 0.3),
    pid_offset=(0.3, 0.6),
    pid_airflow=(0.5, 0.7, 1.0),
    pid_chw=(10.0, 14.0),
    pid_tower=(0.4, 0.8),
    pid_tune_seeds=(100,),
    pid_tune_days=1.0,
    fixed_drl_steps=8_192,
    oracle_specs=1,
    oracle_steps=8_192,
    mpc_horizon=8,
    mpc_block=8,
    mpc_samples=12,
    mpc_iters=2,
    mpc_elites=3,
    mpc_specs=2,
    evo_iterations=1,
    evo_candidates=2,
    evo_steps=4_096,
    small_grid=(2, 2),
    small_expert_steps=8_192,
    small_val_specs=1,
    small_epochs=20,
    small_dagger_rounds=0,
    piecewise_candidates=2,
    small_build_families=("a",),
    piecewise_families=("a",),
    fig11_seeds=(0,),
    fig7_points=3,
    fig7_seeds=(0,),
    fig7_days=1.0,
    fig8_days=40.0,
    fig8_window_days=3.0,
    fig8_steps=8_192,
    maml=MAMLSettings(iterations=30, tasks=6, episodes=4, horizon=32),
    pearl=PEARLSettings(iterations=30, grad_steps=25, meta_batch=6),
)

# what the tests run: quick, smaller still
SMOKE = dataclasses.replace(
    QUICK,
    name="smoke",
    n_fixed_specs=2,
    n_random_specs=0,
    days=0.25,
    pid_kp=(1.0, 2.0),
    pid_ki=(0.3,),
    pid_offset=(0.5,),
    pid_airflow=(0.6, 1.0),
    pid_tune_days=0.5,
    fixed_drl_steps=4_096,
    oracle_steps=4_096,
    mpc_horizon=4,
    mpc_block=4,
    mpc_samples=6,
    mpc_iters=1,
    mpc_specs=1,
    evo_steps=2_048,
    small_expert_steps=4_096,
    small_epochs=3,
    fig7_points=2,
    fig7_days=0.25,
    fig8_days=2.0,
    fig8_window_days=0.5,
    fig8_steps=4_096,
    maml=MAMLSettings(iterations=3, tasks=2, episodes=2, horizon=8),
    pearl=PEARLSettings(
        iterations=3, warmup_iterations=1, horizon=8, grad_steps=4, meta_batch=2, batch=16, context=8
    ),
)

BUDGETS = {b.name: b for b in (QUICK, FULL, SMOKE)}


def get_budget(name: str) -> Budget:
    try:
        return BUDGETS[name]
    except KeyError:
        raise ValueError(f"unknown budget {name!r}; choose one of {sorted(BUDGETS)}") from None
