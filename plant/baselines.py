"""Reference controllers on the plant: constant actions and the search for the cheapest feasible one.

`best_constant_action` grids the physical action space, runs every candidate on the same seeded days in one
batched simulation and returns the cheapest candidate that keeps the SLA. The offline pipeline compares its
experts against it, and the feasibility tests use it to show every envelope corner can be held.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from plant.core import DCManager
from plant.spec import FamilySpec, get_family

# Price of water relative to electricity for the combined objective (family e): $0.10/kWh, $5/m3.
WATER_KWH_PER_L = 0.05


def objective_cost(fs: FamilySpec, hvac_energy_kwh: np.ndarray, water_l: np.ndarray) -> np.ndarray:
    """The family objective to minimise: HVAC kWh (o1), water L (o2) or kWh + 0.05 kWh/L x water."""
    if fs.objective == "energy":
        return hvac_energy_kwh
    if fs.objective == "water":
        return water_l
    return hvac_energy_kwh + WATER_KWH_PER_L * water_l


@dataclass(frozen=True)
class ConstantResult:
    action: dict[str, float]
    feasible: bool
    cost: float
    mean_violation: float
    max_temperature: float
    mean_temperature: float
    hvac_energy: float
    water: float
    it_energy: float


# Grid resolution per action (physical step between levels).
GRID_STEP = {
    "supply_air_temperature_setpoint": 1.0,
    "airflow_fraction": 0.1,
    "dehumidifier_command": 0.25,
    "chilled_water_setpoint": 2.0,
    "tower_fan_speed": 0.2,
}


def default_grid(fs: FamilySpec, scale: float = 1.0) -> list[dict[str, float]]:
    """Cartesian grid over the physical action bounds (`GRID_STEP` x `scale` between levels)."""
    levels = []
    for v in fs.actions:
        n = max(2, round((v.high - v.low) / (GRID_STEP[v.name] * scale)) + 1)
        levels.append(np.linspace(v.low, v.high, n))
    return [dict(zip(fs.action_names, combo, strict=True)) for combo in itertools.product(*levels)]


def evaluate_constant(
    family: str | FamilySpec,
    mu: Any,
    psi: Any,
    actions: list[dict[str, float]],
    seeds: tuple[int, ...] = (0, 1),
    days: float = 1.0,
    tolerance: float = 1e-3,
) -> list[ConstantResult]:
    """Run each constant physical action on the same seeded days; one result per action."""
    fs = family if isinstance(family, FamilySpec) else get_family(family)
    n = len(actions) * len(seeds)
    sim = DCManager(fs, [mu] * n, [psi] * n, days=days)
    act = np.array([[a[k] for k in fs.action_names] for a in actions for _ in seeds])
    for i in range(n):
        sim.reset_one(i, np.random.default_rng(seeds[i % len(seeds)]))
    viol = np.zeros(n)
    hviol = np.zeros(n)
    tmax = np.full(n, -np.inf)
    tsum = np.zeros(n)
    hvac = np.zeros(n)
    water = np.zeros(n)
    it = np.zeros(n)
    for _ in range(sim.episode_steps):
        sim.set_actions(act)
        m = sim.step()
        viol += m["temperature_violation"]
        hviol += m["humidity_violation"]
        tmax = np.maximum(tmax, m["zone_air_temperature"])
        tsum += m["zone_air_temperature"]
        hvac += m["hvac_energy"]
        water += m["water"]
        it += m["it_energy"]
    steps = sim.episode_steps
    k = len(seeds)
    out = []
    for j, a in enumerate(actions):
        s = slice(j * k, (j + 1) * k)
        mv = float(viol[s].mean() / steps)
        mh = float(hviol[s].mean() / steps)
        cost = float(objective_cost(fs, hvac[s], water[s]).mean())
        out.append(
            ConstantResult(
                action=dict(a),
                feasible=mv <= tolerance and mh <= tolerance,
                cost=cost,
                mean_violation=mv + mh,
                max_temperature=float(tmax[s].max()),
                mean_temperature=float(tsum[s].mean() / steps),
                hvac_energy=float(hvac[s].mean()),
                water=float(water[s].mean()),
                it_energy=float(it[s].mean()),
            )
        )
    return out


def best_constant_action(
    family: str | FamilySpec,
    mu: Any,
    psi: Any,
    seeds: tuple[int, ...] = (0, 1),
    days: float = 1.0,
    scale: float = 1.0,
    refine: bool = True,
) -> ConstantResult | None:
    """Cheapest constant action that keeps the SLA on every seed (None when no grid point does).

    A grid (`GRID_STEP` x `scale`) is followed, when `refine`, by a grid of half the spacing around the best
    feasible point.
    """
    fs = family if isinstance(family, FamilySpec) else get_family(family)
    results = evaluate_constant(fs, mu, psi, default_grid(fs, scale), seeds, days)
    feasible = [r for r in results if r.feasible]
    if not feasible:
        return None
    best = min(feasible, key=lambda r: r.cost)
    if not refine:
        return best
    levels = []
    for v in fs.actions:
        step = GRID_STEP[v.name] * scale
        c = best.action[v.name]
        levels.append(np.unique(np.clip(np.linspace(c - step / 2, c + step / 2, 3), v.low, v.high)))
    fine = [dict(zip(fs.action_names, combo, strict=True)) for combo in itertools.product(*levels)]
    fine_ok = [r for r in evaluate_constant(fs, mu, psi, fine, seeds, days) if r.feasible]
    return min([best, *fine_ok], key=lambda r: r.cost)
