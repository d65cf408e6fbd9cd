"""Every envelope corner is feasible with some constant action, and the cheapest one lives near the SLA edge."""

from __future__ import annotations

import pytest

from plant.baselines import best_constant_action
from plant.spec import get_family

CORNERS = [(m, t) for m in (100.0, 150.0) for t in (22.0, 27.0)]


@pytest.mark.slow
@pytest.mark.parametrize("family", list("abde"))
@pytest.mark.parametrize(("mu", "setpoint"), CORNERS)
def test_corner_feasible_and_cheapest_near_upper_edge(family: str, mu: float, setpoint: float) -> None:
    fs = get_family(family)
    scale = 1.5 if len(fs.actions) > 3 else 1.0  # coarser grid keeps 4-d searches short
    best = best_constant_action(family, mu, setpoint, seeds=(0, 1), scale=scale)
    assert best is not None, f"no constant action holds ({mu}, {setpoint}) for family {family}"
    upper = setpoint + fs.sla["temperature_band"]
    # energy/water optimum rides the upper edge: the hottest step is within 0.5 C of the upper limit
    # feasible means mean violation <= 0.001 C: single steps may graze the edge by < 0.15 C
    assert upper - 0.5 <= best.max_temperature <= upper + 0.15


@pytest.mark.slow
@pytest.mark.parametrize(("mu", "setpoint"), CORNERS)
@pytest.mark.parametrize("humidity", [50.0, 60.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_humidity_corner_feasible_per_day(mu: float, setpoint: float, humidity: float, seed: int) -> None:
    """Family c: for each corner and weather day some constant action holds both SLAs."""
    psi = {"temperature_setpoint": setpoint, "humidity_setpoint": humidity}
    best = best_constant_action("c", mu, psi, seeds=(seed,))
    assert best is not None, f"no constant action holds {psi} at {mu} servers on seed {seed}"
    assert best.max_temperature >= setpoint + 1.0 - 0.7


def test_cheaper_action_near_edge_than_far_from_it() -> None:
    """Trade-off: holding the zone 1.5 C below the upper edge costs measurably more energy."""
    from plant.baselines import evaluate_constant

    edge, cold = evaluate_constant("a", 120, 24.0, [
        {"supply_air_temperature_setpoint": 18.0, "airflow_fraction": 0.6},
        {"supply_air_temperature_setpoint": 16.5, "airflow_fraction": 0.6},
    ])  # fmt: skip
    assert edge.mean_temperature > cold.mean_temperature + 1.0
    assert edge.hvac_energy < cold.hvac_energy * 0.97
