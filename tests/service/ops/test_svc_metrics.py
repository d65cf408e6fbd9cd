"""A /metrics scrape parsed with prometheus-client's parser, with the values the steps imply."""

from __future__ import annotations

import time

from prometheus_client.parser import text_string_to_metric_families
from svc_testlib import make_zone, obs_a


def scrape(c) -> dict[tuple[str, tuple], float]:
    out = {}
    for fam in text_string_to_metric_families(c.get("/metrics").text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def test_metrics_values(service):
    admin = service.client("admin")
    make_zone(admin, "m1")
    admin.post("/v1/zones/m1/specs", json={"psi": {"temperature_setpoint": 24.5}, "reason": "x"})
    admin.post(
        "/v1/zones/m1/specs",
        json={
            "mu": {"server_units": 160},
            "psi": {"temperature_setpoint": 24},
            "allow_extrapolation": True,
            "reason": "x",
        },
    )
    ic = service.client("integrator")
    meters = {"hvac_power": 30.0, "water": 45.0}
    ic.post("/v1/zones/m1/actions", json={"timestamp": time.time(), "observation": obs_a(), "meters": meters})
    ic.post(
        "/v1/zones/m1/actions",
        json={"timestamp": time.time(), "observation": obs_a(zone_air_temperature=26.0)},
    )
    ic.post(
        "/v1/zones/m1/actions",
        json={"timestamp": time.time() - 9999, "observation": obs_a(zone_air_temperature=24.0)},
    )
    m = scrape(service.client(None))
    fam = (("family", "a"),)
    assert m[("dcopilot_spec_revisions_total", (("family", "a"), ("source", "operator")))] == 3
    assert m[("dcopilot_extrapolations_total", fam)] == 1
    assert m[("dcopilot_policy_generation_seconds_count", fam)] == 3
    assert m[("dcopilot_actions_total", (("family", "a"), ("mode", "policy")))] == 1
    assert m[("dcopilot_actions_total", (("family", "a"), ("mode", "fallback")))] == 2
    assert m[("dcopilot_fallback_steps_total", fam)] == 2
    assert (
        m[
            (
                "dcopilot_safety_overrides_total",
                (("family", "a"), ("kind", "fallback"), ("reason", "sla_violation")),
            )
        ]
        == 1
    )
    assert (
        m[("dcopilot_safety_overrides_total", (("family", "a"), ("kind", "fallback"), ("reason", "stale")))]
        == 1
    )
    assert m[("dcopilot_action_compute_seconds_count", fam)] == 3
    zone_t = (("kind", "temperature"), ("zone", "m1"))
    assert m[("dcopilot_zone_violation", zone_t)] == 0.0  # last step back at 24 C
    assert (
        abs(m[("dcopilot_zone_violation_seconds_total", zone_t)] - 1.0 * 900.0) < 1e-9
    )  # 1 C for one 15-min step
    assert m[("dcopilot_zone_sla_ok", (("zone", "m1"),))] == 1.0
    assert m[("dcopilot_zone_fallback_active", (("zone", "m1"),))] == 1.0
    assert abs(m[("dcopilot_zone_pue", (("zone", "m1"),))] - 120.0 / 90.0) < 1e-9
    assert abs(m[("dcopilot_zone_wue", (("zone", "m1"),))] - 45.0 / (90.0 * 0.25)) < 1e-9
    assert (
        m[
            (
                "dcopilot_artefact_info",
                (
                    ("family", "a"),
                    ("hash", m and next(k for k in m if k[0] == "dcopilot_artefact_info")[1][1][1]),
                    ("version", "test-1"),
                ),
            )
        ]
        == 1
    )
    route = (("method", "POST"), ("route", "/v1/zones/{zone_id}/actions"), ("status", "200"))
    assert m[("dcopilot_http_requests_total", route)] == 3
    buckets = [k for k in m if k[0] == "dcopilot_action_compute_seconds_bucket"]
    assert len(buckets) == 12  # 11 explicit buckets + Inf
