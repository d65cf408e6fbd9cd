"""The one constant-action search (plant.baselines.search_constant_action) on a synthetic evaluator, and the
family objective weights it is scored with."""

from __future__ import annotations

import numpy as np

from plant.baselines import ConstantScore, objective_cost, search_constant_action
from plant.spec import WATER_KWH_PER_L, get_family


def _evaluator(calls: list[int]):
    """Violation where a0 < 0.2 (the SLA edge), cost rising with a0 and with |a1 - 0.3|."""

    def evaluate(actions: np.ndarray) -> list[ConstantScore]:
        calls.append(len(actions))
        return [ConstantScore(max(0.0, 0.2 - a[0]), 0.0, float(a[0] + (a[1] - 0.3) ** 2)) for a in actions]

    return evaluate


def test_search_finds_the_cheapest_feasible_point_near_the_sla_edge() -> None:
    calls: list[int] = []
    a, best = search_constant_action(2, _evaluator(calls), lambda s: s.violation <= 1e-9, levels=5, refine=3)
    assert best.violation == 0.0
    assert 0.2 <= a[0] <= 0.2 + 0.5 / 4 + 1e-9  # within the last refinement step of the edge
    assert abs(a[1] - 0.3) <= 0.25
    assert calls[0] == 25 and all(n <= 9 for n in calls[1:]) and len(calls) == 4


def test_search_without_a_feasible_point_returns_the_least_violating() -> None:
    def evaluate(actions: np.ndarray) -> list[ConstantScore]:
        return [ConstantScore(1.0 + float(np.abs(a - 0.5).sum()), 0.0, 0.0) for a in actions]

    a, best = search_constant_action(2, evaluate, lambda s: False, levels=3, refine=2)
    np.testing.assert_allclose(a, [0.5, 0.5])
    assert best.violation == 1.0


def test_objective_cost_uses_the_family_weights() -> None:
    hvac, water = np.array([10.0]), np.array([100.0])
    assert objective_cost(get_family("a"), hvac, water)[0] == 10.0
    assert objective_cost(get_family("d"), hvac, water)[0] == 100.0
    assert objective_cost(get_family("e"), hvac, water)[0] == 10.0 + WATER_KWH_PER_L * 100.0 == 60.0
