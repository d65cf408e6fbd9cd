"""The fallback law's one-zone path (Python floats, what the service runs) computes exactly what its
array path computes (what the plant's batched evaluation runs): same setpoints and the same carried state,
bit for bit, over long random sequences with failed readings (NaN), missing optional inputs and each
action layout (with and without airflow / humidity unit)."""

from __future__ import annotations

import numpy as np
import pytest

from policy_artefact.fallback_law import ActionLayout, FallbackState, LawInputs, fallback_step

LAYOUTS = {
    "supply+airflow": (["supply_air_temperature_setpoint", "airflow_fraction"], [12, 0.3], [28, 1], [18, 1]),
    "supply+airflow+humidity+chiller": (
        [
            "supply_air_temperature_setpoint",
            "airflow_fraction",
            "dehumidifier_command",
            "chilled_water_setpoint",
        ],
        [12, 0.3, -1, 5],
        [28, 1, 1, 12],
        [18, 1, 0, 7],
    ),
    "supply only": (["supply_air_temperature_setpoint"], [12], [28], [18]),
}


def _reading(rng: np.random.Generator, centre: float, spread: float, p_nan: float = 0.08) -> float:
    return float("nan") if rng.random() < p_nan else float(centre + spread * rng.standard_normal())


def _same(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is None and b is None
    x, y = np.asarray(a, dtype=np.float64).reshape(-1), np.asarray(b, dtype=np.float64).reshape(-1)
    return x.shape == y.shape and bool(np.all((x == y) | (np.isnan(x) & np.isnan(y))))


@pytest.mark.parametrize("layout_name", sorted(LAYOUTS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_zone_path_is_bit_identical_to_the_array_path(layout_name: str, seed: int) -> None:
    names, low, high, cons = LAYOUTS[layout_name]
    layout = ActionLayout.build(names, low, high, cons)
    rng = np.random.default_rng(seed)
    start = np.array(cons, dtype=np.float64) + 0.1
    one, many = FallbackState(start.copy()), FallbackState(start.copy()[None, :])
    steps_with_fit = 0
    for k in range(400):
        hum = rng.random() < 0.7
        util = None if k < 3 else _reading(rng, 0.5 + 0.3 * np.sin(k / 9), 0.05)
        x = LawInputs(
            zone_temperature=_reading(rng, 24.0 + 2.0 * np.sin(k / 15), 0.8),
            temperature_setpoint=24.0 if rng.random() > 0.02 else float("nan"),
            supply_temperature=None if rng.random() < 0.05 else _reading(rng, 17.0, 1.5),
            utilisation=util,
            it_power=None if rng.random() < 0.1 else _reading(rng, 60.0 + 80.0 * (util or 0.5), 3.0),
            zone_humidity=_reading(rng, 50.0, 8.0) if hum else None,
            humidity_setpoint=50.0 if hum else None,
        )
        xa = LawInputs(**{f: None if v is None else np.array([v]) for f, v in vars(x).items()})
        out1, one = fallback_step(x, one, layout)
        outa, many = fallback_step(xa, many, layout)
        assert out1.shape == (len(names),)
        assert _same(out1, outa[0]), (k, out1, outa[0])
        assert _same(one.error, many.error) and _same(one.utilisation, many.utilisation)
        assert _same(one.load_fit, many.load_fit) and _same(one.humidity_error, many.humidity_error)
        steps_with_fit += one.load_fit is not None and one.load_fit[0] > 8
        assert np.all(out1 >= layout.low) and np.all(out1 <= layout.high)
    assert steps_with_fit > 100  # the fitted load model was exercised, not only the prior
