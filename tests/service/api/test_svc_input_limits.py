"""Hard physical limits on specs, the weights JSON against its published schema, and the telemetry
sustain window measured in arrival time as well as sample time."""

from __future__ import annotations

import re
import time

import jsonschema
import pytest
from svc_testlib import make_zone

RFC3339 = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:\d\d)$")


@pytest.mark.parametrize(
    ("mu", "psi", "field", "text"),
    [
        (1e300, 24.0, "mu.server_units", "hard limit (0, 1500] servers"),
        (-5.0, 24.0, "mu.server_units", "physically implausible"),
        (120.0, -1e300, "psi.temperature_setpoint", "hard limit [10, 40] C"),
        (120.0, 75.2, "psi.temperature_setpoint", "looks like Fahrenheit (75.2 F = 24.0 C)"),
    ],
)
def test_hard_limits_hold_whatever_allow_extrapolation_says(shared_service, mu, psi, field, text) -> None:
    c = shared_service.client("operator")
    make_zone(c, "lim")
    before = c.get("/v1/zones/lim/specs").json()["specs"]
    r = c.post(
        "/v1/zones/lim/specs",
        json={
            "mu": {"server_units": mu},
            "psi": {"temperature_setpoint": psi},
            "allow_extrapolation": True,
            "reason": "limit test",
        },
    )
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "invalid_input" and err["field"] == field and text in err["message"]
    assert c.get("/v1/zones/lim/specs").json()["specs"] == before  # nothing recorded


def test_mild_extrapolation_is_still_accepted_and_flagged(shared_service) -> None:
    c = shared_service.client("operator")
    make_zone(c, "lim2")
    r = c.post(
        "/v1/zones/lim2/specs",
        json={
            "mu": {"server_units": 170},
            "psi": {"temperature_setpoint": 28.0},
            "allow_extrapolation": True,
            "reason": "limit test",
        },
    )
    assert r.status_code == 201 and r.json()["extrapolated"], r.text


def test_weights_json_matches_its_published_schema(shared_service) -> None:
    c = shared_service.client("operator")
    spec = make_zone(c, "lim3")["active_spec"]
    doc = c.get("/openapi.json").json()
    op = doc["paths"]["/v1/policies/{policy_id}/weights"]["get"]
    schema = {
        **op["responses"]["200"]["content"]["application/json"]["schema"],
        **{"components": doc["components"]},
    }
    body = c.get(f"/v1/policies/{spec['policy_id']}/weights", params={"format": "json"}).json()
    jsonschema.validate(body, schema)
    assert RFC3339.match(body["policy"]["created_at"]), body["policy"]["created_at"]
    norm = body["normalisation"]
    assert len(norm["obs_mean"]) == len(norm["obs_std"]) == len(body["observations"])
    assert isinstance(norm["spec"], str) and isinstance(norm["action"], str)


def _samples(n: float, start: float, count: int) -> list[dict]:
    out = []
    for i in range(count):
        u = 0.3 + 0.4 * (i % 7) / 6
        out.append({"timestamp": start + 60 * i, "it_power": n * (0.5 + 0.5 * u), "workload_utilisation": u})
    return out


def test_one_post_spanning_the_window_does_not_regenerate(shared_service) -> None:
    """60 minutes of samples at 140 units in one post (the active spec says 120): the change is pending
    but has not lasted in arrival time, so nothing is regenerated yet."""
    c = shared_service.client("operator")
    make_zone(c, "lim4")
    ic = shared_service.client("integrator")
    t0 = time.time() - 7200
    r = ic.post("/v1/zones/lim4/telemetry", json={"samples": _samples(140.0, t0, 60)})
    body = r.json()
    assert r.status_code == 200 and abs(body["mu_estimate"] - 140.0) < 1e-6, body
    assert not body["regenerated"] and body["pending_since"] is not None
    r = ic.post("/v1/zones/lim4/telemetry", json={"samples": _samples(140.0, t0 + 3600, 60)})
    assert not r.json()["regenerated"]  # a second post seconds later: still not 30 min of arrival time
    assert c.get("/v1/zones/lim4").json()["active_spec"]["mu"]["server_units"] == 120.0


def test_zone_clock_one_post_does_not_regenerate_but_later_posts_do(start_service, sqlite_url, models_dir):
    svc = start_service(sqlite_url, models_dir, DCOPILOT_STALENESS_CLOCK="zone")
    c = svc.client("admin")
    make_zone(c, "lim5")
    t0 = 1.7e9
    r = c.post("/v1/zones/lim5/telemetry", json={"samples": _samples(140.0, t0, 60)})
    assert not r.json()["regenerated"] and r.json()["pending_since"] is not None
    r = c.post("/v1/zones/lim5/telemetry", json={"samples": _samples(140.0, t0 + 3600, 20)})
    assert not r.json()["regenerated"]  # 19 min of arrival (zone) time since the change was first seen
    r = c.post("/v1/zones/lim5/telemetry", json={"samples": _samples(140.0, t0 + 4800, 20)})
    assert r.json()["regenerated"], r.json()
