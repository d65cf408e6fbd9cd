"""A psi-only spec post takes mu from the zone's telemetry estimate; a flagged estimate outside the trained
envelope is used only as the envelope edge (as the estimator's own regenerations do), so an operator's
SLA change on such a zone is accepted instead of refused for a mu nobody posted."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from conftest import ROOT

from policy_artefact import load_artefact
from service.specs.service import mu_source, validate


@pytest.fixture(scope="module")
def art():
    return load_artefact(ROOT / "models" / "a")


def test_flagged_estimate_is_clipped_to_the_envelope_edge(art):
    zone = SimpleNamespace(id="z", mu_estimate=47.67, mu_estimate_status="outside_envelope")
    assert mu_source(zone, art, None, None) == "telemetry_estimate"
    mu, psi, violations = validate(zone, art, None, None, {"temperature_setpoint": 26.0})
    assert mu == {"server_units": 100.0} and psi == {"temperature_setpoint": 26.0} and violations == []
    zone.mu_estimate = 171.2
    assert validate(zone, art, None, None, {"temperature_setpoint": 26.0})[0] == {"server_units": 150.0}


def test_an_unflagged_estimate_and_a_posted_mu_are_used_as_they_are(art):
    zone = SimpleNamespace(id="z", mu_estimate=131.26, mu_estimate_status="ok")
    assert validate(zone, art, None, None, {"temperature_setpoint": 24.0})[0] == {"server_units": 131.26}
    # a mu the operator posts is checked, never clipped: outside the envelope is reported
    _, _, violations = validate(zone, art, None, {"server_units": 60.0}, {"temperature_setpoint": 24.0})
    assert violations and "mu.server_units=60" in violations[0]
