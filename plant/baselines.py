"""Reference controllers on the plant: constant actions and the search for the cheapest feasible one.

`search_constant_action` grids the normalised action space, scores every candidate on the same seeded
episodes in one batch and refines around the best; `best_constant_action` runs it on the physical grid
`GRID_STEP` with `evaluate_constant`. The offline pipeline runs the same search with its own episode
runner to compare its experts against it, and the feasibility tests use it to show every envelope corner
can be held.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from plant.core import DCManager
from plant.spec import FamilySpec, get_family


def objective_cost(fs: FamilySpec, hvac_energy_kwh: np.ndarray, water_l: np.ndarray) -> np.ndarray:
    """The family objective to minimise, weighted by ``fs.objective_weights``: HVAC kWh (o1), water L (o2)
    or kWh + ``plant.spec.WATER_KWH_PER_L`` x water (family e)."""
    energy_weight, water_weight = fs.objective_weights
    return energy_weight * np.asarray(hvac_energy_kwh) + water_weight * np.asarray(water_l)


@dataclass(frozen=True)
class ConstantScore:
    """One candidate constant action's score: mean violations and the cost to minimise."""

    temperature_violation: float
    humidity_violation: float
    cost: float

    @property
    def violation(self) -> float:
        return self.temperature_violation + self.humidity_violation


S = TypeVar("S", bound=ConstantScore)


@dataclass(frozen=True)
class ConstantResult(ConstantScore):
    """A constant physical action's outcome over the seeded days of :func:`evaluate_constant`."""

    action: dict[str, float]
    feasible: bool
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
    levels = [np.linspace(v.low, v.high, n) for v, n in zip(fs.actions, grid_levels(fs, scale), strict=True)]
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
                temperature_violation=mv,
                humidity_violation=mh,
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


def search_constant_action(
    n_actions: int,
    evaluate: Callable[[np.ndarray], Sequence[S]],
    feasible: Callable[[S], bool],
    levels: int | Sequence[int] = 5,
    refine: int = 2,
) -> tuple[np.ndarray, S]:
    """The best constant normalised action: a full grid of ``levels`` per action dimension over [-1, 1],
    then ``refine`` rounds of a 3-level grid around the best so far (one grid step wide, then halving).

    ``evaluate(actions (n, n_actions))`` scores every candidate on the same episodes in one batch. Best =
    the cheapest feasible candidate, else the least-violating one. This is the one constant-action search:
    the plant's feasibility checks (:func:`best_constant_action`) and the offline pipeline's expert quality
    table both call it with their own evaluator."""
    lv0 = [int(levels)] * n_actions if isinstance(levels, int) else [int(n) for n in levels]
    if len(lv0) != n_actions:
        raise ValueError(f"need {n_actions} level counts, got {len(lv0)}")
    center = np.zeros(n_actions)
    half = np.ones(n_actions)
    best_a: np.ndarray | None = None
    best: S | None = None
    for r in range(refine + 1):
        lv = [max(3, n) for n in lv0] if r == 0 else [3] * n_actions
        axes = [
            np.clip(np.linspace(c - h, c + h, n), -1, 1) for c, h, n in zip(center, half, lv, strict=True)
        ]
        grid = np.unique(np.array(np.meshgrid(*axes, indexing="ij")).reshape(n_actions, -1).T, axis=0)
        scores = list(evaluate(grid))
        ok = [i for i, sc in enumerate(scores) if feasible(sc)]
        if ok:
            i = min(ok, key=lambda j: scores[j].cost)
        else:
            i = min(range(len(scores)), key=lambda j: scores[j].violation)
        if best is None or _better(scores[i], best, feasible):
            best_a, best = grid[i], scores[i]
        assert best_a is not None
        center = best_a
        half = half / (np.array(lv) - 1) if r == 0 else half / 2.0
    assert best_a is not None and best is not None
    return best_a, best


def _better(a: S, b: S, feasible: Callable[[S], bool]) -> bool:
    fa, fb = feasible(a), feasible(b)
    if fa != fb:
        return fa
    if fa:
        return a.cost < b.cost
    return a.violation < b.violation


def grid_levels(fs: FamilySpec, scale: float = 1.0) -> list[int]:
    """Levels per action so that neighbours are `GRID_STEP` x `scale` apart in physical units."""
    return [max(2, round((v.high - v.low) / (GRID_STEP[v.name] * scale)) + 1) for v in fs.actions]


def best_constant_action(
    family: str | FamilySpec,
    mu: Any,
    psi: Any,
    seeds: tuple[int, ...] = (0, 1),
    days: float = 1.0,
    scale: float = 1.0,
    refine: int = 2,
    tolerance: float = 1e-3,
) -> ConstantResult | None:
    """Cheapest constant action that keeps the SLA (mean violation <= `tolerance`) on every seed, None when
    no candidate does: :func:`search_constant_action` from a grid of `GRID_STEP` x `scale` spacing."""
    fs = family if isinstance(family, FamilySpec) else get_family(family)

    def evaluate(actions: np.ndarray) -> list[ConstantResult]:
        phys = fs.action_to_physical(actions)
        return evaluate_constant(
            fs, mu, psi, [dict(zip(fs.action_names, a, strict=True)) for a in phys], seeds, days, tolerance
        )

    _, best = search_constant_action(
        len(fs.actions), evaluate, lambda r: r.feasible, grid_levels(fs, scale), refine
    )
    return best if best.feasible else None
