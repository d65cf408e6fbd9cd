"""Every bad-input case gets a 4xx naming the field (and the valid range) and leaves the registry as it was."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a

NOW = time.time()
GOOD_SPEC = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "bad-input test"}


def raw(body: str) -> dict:
    return {"content": body.encode(), "headers": {"content-type": "application/json"}}


# (name, method, path, request kwargs, status, field, text that must be in the message)
CASES = [
    (
        "spec_nan",
        "post",
        "/v1/zones/bz/specs",
        raw('{"mu": {"server_units": NaN}, "psi": {"temperature_setpoint": 24}, "reason": "x"}'),
        422,
        "mu.server_units",
        "finite",
    ),
    (
        "spec_inf",
        "post",
        "/v1/zones/bz/specs",
        raw('{"mu": {"server_units": 120}, "psi": {"temperature_setpoint": Infinity}, "reason": "x"}'),
        422,
        "psi.temperature_setpoint",
        "finite",
    ),
    (
        "spec_string",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"server_units": "120"}, "psi": {"temperature_setpoint": 24}, "reason": "x"}},
        422,
        "mu.server_units",
        "",
    ),
    (
        "spec_bool",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"server_units": True}, "psi": {"temperature_setpoint": 24}, "reason": "x"}},
        422,
        "mu.server_units",
        "",
    ),
    (
        "spec_unknown_mu",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"servers": 120}, "psi": {"temperature_setpoint": 24}, "reason": "x"}},
        422,
        "mu.servers",
        "server_units",
    ),
    (
        "spec_missing_psi_name",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"server_units": 120}, "psi": {}, "reason": "x"}},
        422,
        "psi.temperature_setpoint",
        "temperature_setpoint",
    ),
    (
        "spec_out_of_envelope",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 30}, "reason": "x"}},
        422,
        "psi.temperature_setpoint",
        "[22, 27]",
    ),
    (
        "spec_wrong_family",
        "post",
        "/v1/zones/bz/specs",
        {"json": {**GOOD_SPEC, "family": "c"}},
        422,
        "family",
        "'a'",
    ),
    (
        "spec_wrong_unit",
        "post",
        "/v1/zones/bz/specs",
        {"json": {**GOOD_SPEC, "units": {"temperature_setpoint": "kW"}}},  # F is converted (test_svc_units)
        422,
        "units.temperature_setpoint",
        "'C'",
    ),
    (
        "spec_unknown_field",
        "post",
        "/v1/zones/bz/specs",
        {"json": {**GOOD_SPEC, "sla": 1}},
        422,
        "sla",
        "unknown",
    ),
    (
        "spec_missing_reason",
        "post",
        "/v1/zones/bz/specs",
        {"json": {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}}},
        422,
        "reason",
        "required",
    ),
    (
        "spec_blank_reason",
        "post",
        "/v1/zones/bz/specs",
        {"json": {**GOOD_SPEC, "reason": "   "}},
        422,
        "reason",
        "why",
    ),
    (
        "zone_spec_missing_reason",
        "put",
        "/v1/zones/bz",
        {"json": {"family": "a", "spec": {"psi": {"temperature_setpoint": 24}}}},
        422,
        "spec.reason",
        "required",
    ),
    (
        "rollback_unknown_revision",
        "post",
        "/v1/zones/bz/specs/99/rollback",
        {"json": {"reason": "x"}},
        404,
        "revision",
        "no revision 99",
    ),
    (
        "rollback_active_revision",
        "post",
        "/v1/zones/bz/specs/1/rollback",
        {"json": {"reason": "x"}},
        409,
        "revision",
        "already",
    ),
    (
        "rollback_missing_reason",
        "post",
        "/v1/zones/bz/specs/1/rollback",
        {"json": {}},
        422,
        "reason",
        "required",
    ),
    (
        "rollback_bad_revision",
        "post",
        "/v1/zones/bz/specs/0/rollback",
        {"json": {"reason": "x"}},
        422,
        "revision",
        "",
    ),
    (
        "preview_out_of_range_name",
        "post",
        "/v1/zones/bz/specs/preview",
        {"json": {"psi": {"temperature": 24}}},
        422,
        "psi.temperature",
        "temperature_setpoint",
    ),
    ("spec_unknown_zone", "post", "/v1/zones/nosuch/specs", {"json": GOOD_SPEC}, 404, "zone_id", "nosuch"),
    ("spec_not_json", "post", "/v1/zones/bz/specs", raw("{mu:"), 422, None, "JSON"),
    (
        "zone_unknown_family",
        "put",
        "/v1/zones/bz2",
        {"json": {"family": "zz"}},
        404,
        "family",
        "loaded families",
    ),
    ("zone_bad_id", "put", "/v1/zones/Bad%20Id", {"json": {"family": "a"}}, 422, "zone_id", ""),
    (
        "zone_spec_wrong_family",
        "put",
        "/v1/zones/bz",
        {"json": {"family": "a", "spec": {**GOOD_SPEC, "family": "c"}}},
        422,
        "spec.family",
        "'a'",
    ),
    (
        "action_nan",
        "post",
        "/v1/zones/bz/actions",
        raw('{"timestamp": ' + repr(NOW) + ', "observation": {"zone_air_temperature": NaN}}'),
        422,
        "observation.zone_air_temperature",
        "[10, 45] C",
    ),
    (
        "action_missing",
        "post",
        "/v1/zones/bz/actions",
        {"json": {"timestamp": NOW, "observation": obs_a(it_power=None)}},
        422,
        "observation.it_power",
        "[0, 250] kW",
    ),
    (
        "action_absent_name",
        "post",
        "/v1/zones/bz/actions",
        {
            "json": {
                "timestamp": NOW,
                "observation": {k: v for k, v in obs_a().items() if k != "outdoor_wet_bulb"},
            }
        },
        422,
        "observation.outdoor_wet_bulb",
        "[-15, 35] C",
    ),
    (
        "action_unknown_name",
        "post",
        "/v1/zones/bz/actions",
        {"json": {"timestamp": NOW, "observation": obs_a(zone_temp=24.0)}},
        422,
        "observation.zone_temp",
        "zone_air_temperature",
    ),
    (
        "action_unknown_name_fallback_mode",
        "post",
        "/v1/zones/bz/actions",
        {"json": {"timestamp": NOW, "on_invalid": "fallback", "observation": obs_a(zone_temp=24.0)}},
        422,
        "observation.zone_temp",
        "",
    ),
    (
        "action_out_of_range",
        "post",
        "/v1/zones/bz/actions",
        {"json": {"timestamp": NOW, "observation": obs_a(zone_air_temperature=80.0)}},
        422,
        "observation.zone_air_temperature",
        "[10, 45] C",
    ),
    (
        "action_string",
        "post",
        "/v1/zones/bz/actions",
        {"json": {"timestamp": NOW, "observation": obs_a(it_power="90")}},
        422,
        "observation.it_power",
        "",
    ),
    (
        "action_timestamp_nan",
        "post",
        "/v1/zones/bz/actions",
        raw('{"timestamp": NaN, "observation": {}}'),
        422,
        "timestamp",
        "finite",
    ),
    (
        "action_unknown_zone",
        "post",
        "/v1/zones/nosuch/actions",
        {"json": {"timestamp": NOW, "observation": obs_a()}},
        404,
        "zone_id",
        "nosuch",
    ),
    (
        "telemetry_negative_power",
        "post",
        "/v1/zones/bz/telemetry",
        {"json": {"samples": [{"timestamp": NOW, "it_power": -1, "workload_utilisation": 0.5}]}},
        422,
        "samples.0.it_power",
        "0",
    ),
    (
        "telemetry_power_range",
        "post",
        "/v1/zones/bz/telemetry",
        {"json": {"samples": [{"timestamp": NOW, "it_power": 900, "workload_utilisation": 0.5}]}},
        422,
        "samples.0.it_power",
        "[0, 250]",
    ),
    (
        "telemetry_util_range",
        "post",
        "/v1/zones/bz/telemetry",
        {"json": {"samples": [{"timestamp": NOW, "it_power": 90, "workload_utilisation": 1.5}]}},
        422,
        "samples.0.workload_utilisation",
        "1",
    ),
    (
        "telemetry_nan",
        "post",
        "/v1/zones/bz/telemetry",
        raw('{"samples": [{"timestamp": ' + repr(NOW) + ', "it_power": NaN, "workload_utilisation": 0.5}]}'),
        422,
        "samples.0.it_power",
        "finite",
    ),
    (
        "telemetry_unknown_extra",
        "post",
        "/v1/zones/bz/telemetry",
        {
            "json": {
                "samples": [
                    {"timestamp": NOW, "it_power": 90, "workload_utilisation": 0.5, "extra": {"foo": 1}}
                ]
            }
        },
        422,
        "samples.0.extra.foo",
        "known names",
    ),
    ("telemetry_empty", "post", "/v1/zones/bz/telemetry", {"json": {"samples": []}}, 422, "samples", ""),
    ("policy_bad_id", "get", "/v1/policies/nope", {}, 422, "policy_id", ""),
    ("specs_bad_limit", "get", "/v1/zones/bz/specs?limit=0", {}, 422, "limit", "1"),
]


def _snapshot(c) -> dict:
    z = c.get("/v1/zones/bz").json()
    specs = c.get("/v1/zones/bz/specs").json()["specs"]
    return {
        "version": z["version"],
        "specs": len(specs),
        "mu": z["mu_estimate"],
        "zones": len(c.get("/v1/zones").json()["zones"]),
    }


@pytest.fixture(scope="module")
def client(shared_service):
    c = shared_service.client("admin")
    make_zone(c, "bz")
    return c


@pytest.mark.parametrize(
    ("name", "method", "path", "kw", "status", "field", "text"), CASES, ids=[c[0] for c in CASES]
)
def test_bad_input(client, name, method, path, kw, status, field, text):
    before = _snapshot(client)
    r = client.request(method.upper(), path, **kw)
    assert r.status_code == status, r.text
    err = r.json()["error"]
    assert set(err) <= {"code", "message", "field", "errors"}
    assert err["field"] == field, err
    if "errors" in err:  # every bad field; the first is the one named
        assert err["errors"][0]["field"] == field and len(err["errors"]) >= 1, err
    assert text in err["message"], err
    assert _snapshot(client) == before
