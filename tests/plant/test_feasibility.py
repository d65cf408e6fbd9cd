"""Every envelope corner is feasible with some constant action, and the cheapest one lives near the SLA edge.

The same holds on every plant variant (plant.variants(), training and held-out alike)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from plant.baselines import best_constant_action
from plant.spec import get_family
from plant.variants import get_variant, variants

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


def _variant_cases() -> list[tuple[str, str, float, float]]:
    """Each variant on the families that test its plant, at every corner: (a) for zone 1 (its feasible set
    is also that of (d) and (e), whose chilled-water setpoint and tower fan only add freedom), (d) for the
    variant that changes the water side, (b) and (c) for zone 2."""
    cases = []
    for v in variants():
        cases += [(v.name, f) for f in (("b", "c") if v.base == "zone2" else ("a",))]
    return [(v, f, mu, sp) for v, f in [*cases, ("z1-weak-coil", "d")] for mu, sp in CORNERS]


@pytest.mark.slow
@pytest.mark.parametrize(("variant", "family", "mu", "setpoint"), _variant_cases())
def test_variant_corner_feasible(variant: str, family: str, mu: float, setpoint: float) -> None:
    """Every plant variant (training and held-out) keeps a constant action that holds the SLA at every
    envelope corner, so a violation on a variant is the controller's fault, not the plant's. As for the
    nominal scenes: temperature corners on both seeded days; (c)'s humidity corners per day (seed 0)."""
    fs = replace(get_family(family), scene=str(get_variant(variant).path))
    scale = 1.5 if len(fs.actions) > 3 else 1.0  # coarser grid keeps 4-d searches short
    humidities, seeds = ((50.0, 60.0), (0,)) if family == "c" else ((None,), (0, 1))
    for hum in humidities:
        psi = setpoint if hum is None else {"temperature_setpoint": setpoint, "humidity_setpoint": hum}
        best = best_constant_action(fs, mu, psi, seeds=seeds, scale=scale)
        assert best is not None, f"variant {variant}: no constant action holds {psi} at {mu} servers"
