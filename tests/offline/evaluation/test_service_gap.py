"""`offline.evaluation service-gap`: reference controllers on the service's scenes of a plant."""

from __future__ import annotations

from typing import Any

import numpy as np

from offline.evaluation.service_gap import reference_objective, table
from plant.safety_eval import Case


class Constant:
    """One fixed action for every scene (physical units, as the plant's ``set_actions`` takes them)."""

    def __init__(self, supply: float, airflow: float) -> None:
        self.a = np.array([supply, airflow])

    def reset(self, sim: Any) -> None:
        self.n = sim.n

    def act(self, sim: Any, obs: np.ndarray) -> np.ndarray:
        return np.tile(self.a, (self.n, 1))


def test_reference_objective_charges_cooling_and_counts_the_band() -> None:
    """The service's three scenes on the nominal zone-1 plant (setpoints 22 / 24.5 / 27 C), a quarter day:
    no constant action holds all three bands; more cooling always costs more HVAC per kWh of IT; the PI
    (one setpoint tracker per scene) holds them at less cost than the coldest constant."""
    from offline.evaluation.pid import VectorPI, default_gains
    from plant.spec import get_family

    case = Case(None, "a")
    cold = reference_objective(case, Constant(14.0, 1.0), 0.25, 8, 180)
    mid = reference_objective(case, Constant(18.0, 0.6), 0.25, 8, 180)
    warm = reference_objective(case, Constant(22.0, 0.3), 0.25, 8, 180)
    assert cold["objective"] > mid["objective"] > warm["objective"] > 0.0
    assert min(cold["mean_violation"], mid["mean_violation"], warm["mean_violation"]) > 0.1
    assert cold["out_of_band"] == 1.0 and warm["out_of_band"] == 1.0  # too cold / too warm everywhere
    pi = reference_objective(case, VectorPI(get_family("a"), default_gains()), 0.25, 8, 180)
    assert pi["mean_violation"] < 0.05 and pi["objective"] < cold["objective"]


def test_table_prints_the_gaps_in_percent() -> None:
    row = {
        "family": "e", "plant": "z1-independent", "heldout": True, "service_objective": 1.7, "gap_mpc": 0.034,
        "gap_pid": -0.12, "mean_violation": 0.002, "worst_step": 0.34, "out_of_band": 0.012,
        "fallback_share": 0.01, "pid_violation": 0.001, "pid_out_of_band": 0.021,
    }  # fmt: skip
    text = table([row])
    assert "| e | z1-independent | yes | 1.7000 | +3.4 % | -12.0 % | 0.002 | 0.34 | 1.2 % | 1 % |" in text
