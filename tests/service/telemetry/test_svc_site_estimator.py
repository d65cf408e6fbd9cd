"""A site artefact's server-unit estimator (issue 25): the typed ``mu_estimator.extrapolated`` marks, and
the ratio model using only telemetry inside the utilisation range the identified idle floor rests on."""

from __future__ import annotations

import pytest

from policy_artefact.manifest import FieldError, MuEstimator
from service.telemetry.power_line import Bucket
from service.telemetry.server_units import PowerModel, estimate

SITE = {
    "kind": "linear_power",
    "idle_kw_per_unit": 0.3,
    "peak_kw_per_unit": 1.0,
    "extrapolated": [
        {"parameter": "idle_fraction", "quantity": "workload_utilisation", "low": 0.5, "high": 1.0},
        {"parameter": "inlet_sensitivity", "quantity": "server_inlet_temperature", "low": 19.7, "high": 23.9},
    ],
}


def test_the_marks_are_typed_and_round_trip():
    est = MuEstimator(**SITE)
    assert est.logged_utilisation() == (0.5, 1.0)
    assert est.as_json() == SITE
    plain = MuEstimator(kind="linear_power", idle_kw_per_unit=0.5, peak_kw_per_unit=1.0)
    assert "extrapolated" not in plain.as_json() and plain.logged_utilisation() is None
    with pytest.raises((FieldError, ValueError)):
        MuEstimator(**{**SITE, "extrapolated": [{"parameter": "idle_fraction", "quantity": "x", "low": "a"}]})


def test_power_model_reads_the_typed_section():
    m = PowerModel.from_manifest(MuEstimator(**SITE))
    assert m is not None and m.logged_utilisation == (0.5, 1.0)
    assert m.in_logged_range(0.47) and not m.in_logged_range(0.3)
    assert PowerModel.from_manifest(None) is None


def _flat_buckets(u: float, units: float, model: PowerModel, n: int = 40) -> list[Bucket]:
    """A window at one utilisation (the regression has no spread, so the ratio model answers); the plant
    has no idle floor, so the model's 0.3 floor is wrong below the logged range."""
    p = units * 1.0 * u
    return [Bucket(1.7e9 + 300.0 * i, 1, p, u, model.per_unit_kw(u), None) for i in range(n)]


def test_ratio_model_does_not_lean_on_the_extrapolated_floor():
    marked = PowerModel.from_manifest(MuEstimator(**SITE))
    plain = PowerModel(0.3, 1.0)
    assert marked is not None
    low = _flat_buckets(0.2, 120.0, plain)
    end = low[-1].start + 300.0
    # unmarked: the wrong floor reads 120 servers at u = 0.2 as 120 x 0.2 / 0.44 = 54.5
    e = estimate(low, end, 86400.0, plain)
    assert e is not None and e.method == "ratio" and e.server_units == pytest.approx(54.5, abs=0.2)
    # marked: no bucket inside the logged 0.5..1, so no estimate (nothing to regenerate on)
    assert estimate(low, end, 86400.0, marked) is None
    # inside the logged range the marked model answers
    high = _flat_buckets(0.8, 120.0, marked)
    e = estimate(high, high[-1].start + 300.0, 86400.0, marked)
    assert e is not None and e.server_units == pytest.approx(120.0 * 0.8 / 0.86, rel=1e-6)
