"""The REST contract over real HTTP: families, zones, specs, telemetry, actions, policies, weights."""

from __future__ import annotations

import json
import time

import numpy as np
import safetensors.numpy
from svc_testlib import make_zone, obs_a


def test_health_ready_metrics_open(shared_service):
    c = shared_service.client(None)
    assert c.get("/healthz").json() == {"status": "ok"}
    r = c.get("/readyz")
    assert r.status_code == 200 and r.json()["ready"] and r.json()["families"] == ["a", "c"]
    assert c.get("/metrics").status_code == 200


def test_families(shared_service):
    c = shared_service.client("viewer")
    fams = c.get("/v1/families").json()["families"]
    assert [f["family"] for f in fams] == ["a", "c"]
    a = c.get("/v1/families/a").json()
    assert a["observations"][0] == {"name": "zone_air_temperature", "unit": "C", "low": 10.0, "high": 45.0,
                                    "description": "zone (return) air temperature"}  # fmt: skip
    assert a["mu"][0]["name"] == "server_units" and a["psi"][0]["name"] == "temperature_setpoint"
    assert len(a["artefact_hash"]) == 64 and a["artefact_version"] == "test-1"
    assert {"name", "unit", "low", "high", "conservative"} <= set(a["actions"][0])
    r = c.get("/v1/families/zz")
    assert r.status_code == 404 and r.json()["error"]["field"] == "family"


def test_zone_put_create_update_get_list(shared_service):
    c = shared_service.client("operator")
    r = c.put("/v1/zones/cz1", json={"family": "a", "title": "hall 1"})
    assert r.status_code == 201 and r.json()["active_spec"] is None
    r = c.put("/v1/zones/cz1", json={"family": "a", "title": "hall one", "auto_mu": False})
    assert r.status_code == 200 and r.json()["title"] == "hall one" and r.json()["auto_mu"] is False
    r = c.put("/v1/zones/cz1", json={"family": "c"})
    assert r.status_code == 409 and r.json()["error"]["field"] == "family"
    z = c.get("/v1/zones/cz1").json()
    assert z["family"] == "a" and z["sla"]["state"] == "unknown" and z["mu_estimate"] is None
    assert "cz1" in [z["id"] for z in c.get("/v1/zones").json()["zones"]]
    assert c.get("/v1/zones/nope").status_code == 404


def test_specs_post_list_get(shared_service):
    c = shared_service.client("operator")
    c.put("/v1/zones/cz2", json={"family": "a"})
    ids = []
    for sp in (23.0, 24.0, 25.0):
        r = c.post(
            "/v1/zones/cz2/specs",
            json={"mu": {"server_units": 110}, "psi": {"temperature_setpoint": sp}, "reason": f"set {sp}"},
        )
        assert r.status_code == 201, r.text
        s = r.json()
        assert s["source"] == "operator" and s["inside_envelope"] and not s["extrapolated"] and s["active"]
        assert s["policy_id"].startswith("pol_") and 0 < s["generation_us"] < 1e6
        assert s["actor"].startswith("env:operator")
        ids.append(s["spec_id"])
    page = c.get("/v1/zones/cz2/specs", params={"limit": 2}).json()
    assert [s["revision"] for s in page["specs"]] == [3, 2] and page["next_before"] == 2
    page2 = c.get("/v1/zones/cz2/specs", params={"limit": 2, "before": 2}).json()
    assert [s["revision"] for s in page2["specs"]] == [1] and page2["next_before"] is None
    one = c.get(f"/v1/specs/{ids[0]}").json()
    assert (
        one["psi"] == {"temperature_setpoint": 23.0}
        and one["active"] is False
        and one["reason"] == "set 23.0"
    )
    assert c.get("/v1/specs/999999").status_code == 404
    # psi omitted keeps the active one; mu omitted keeps it too (no telemetry estimate yet)
    r = c.post("/v1/zones/cz2/specs", json={"mu": {"server_units": 140}, "reason": "more servers"})
    assert r.json()["psi"] == {"temperature_setpoint": 25.0}
    z = c.get("/v1/zones/cz2").json()
    assert (
        z["active_spec"]["spec_id"] == r.json()["spec_id"] and z["active_policy_id"] == r.json()["policy_id"]
    )


def test_envelope_refusal_and_extrapolation(shared_service):
    c = shared_service.client("operator")
    make_zone(c, "cz3")
    before = c.get("/v1/zones/cz3").json()
    body = {"mu": {"server_units": 180}, "psi": {"temperature_setpoint": 24}, "reason": "x"}
    r = c.post("/v1/zones/cz3/specs", json=body)
    err = r.json()["error"]
    assert r.status_code == 422 and err["code"] == "outside_envelope" and err["field"] == "mu.server_units"
    assert "[100, 150]" in err["message"]
    assert c.get("/v1/zones/cz3").json()["version"] == before["version"]
    r = c.post("/v1/zones/cz3/specs", json={**body, "allow_extrapolation": True})
    s = r.json()
    assert r.status_code == 201 and s["extrapolated"] and not s["inside_envelope"]
    assert s["envelope_violations"][0].startswith("mu.server_units=180")


def test_action_policy_mode_and_weights_roundtrip(shared_service):
    c = shared_service.client("operator")
    spec = make_zone(c, "cz4")["active_spec"]
    ic = shared_service.client("integrator")
    obs = obs_a()
    r = ic.post("/v1/zones/cz4/actions", json={"timestamp": time.time(), "observation": obs})
    assert r.status_code == 200, r.text
    a = r.json()
    assert a["mode"] == "policy" and a["policy_id"] == spec["policy_id"] and a["spec_id"] == spec["spec_id"]
    assert set(a["setpoints"]) == {"supply_air_temperature_setpoint", "airflow_fraction"}
    safety = a["safety"]  # a first step is limited from what the plant runs now (measured supply air)
    assert {k: safety[k] for k in ("controller", "fallback", "fallback_reasons", "policy_distrusted")} == {
        "controller": "policy",
        "fallback": False,
        "fallback_reasons": [],
        "policy_distrusted": False,
    }
    assert safety["acted"] == bool(safety["overrides"])
    assert {o["kind"] for o in safety["overrides"]} <= {"rate_limit", "envelope"}
    assert safety["handoff"] == {"state": "policy", "in_band_steps": 0, "return_after_steps": 8}
    assert safety["fallback_share"] == 0.0
    assert a["sla"]["ok"] is True and a["compute_us"] > 0
    meta = c.get(f"/v1/policies/{spec['policy_id']}").json()
    assert meta["family"] == "a" and meta["artefact_loaded"] and meta["mu"] == {"server_units": 120.0}
    # the downloaded weights, run as documented, reproduce the service's setpoints
    w = c.get(f"/v1/policies/{spec['policy_id']}/weights")
    assert w.status_code == 200 and w.headers["content-type"] == "application/octet-stream"
    tensors = safetensors.numpy.load(w.content)
    js = c.get(f"/v1/policies/{spec['policy_id']}/weights", params={"format": "json"}).json()
    assert js["format"] == "dcopilot-main-policy-v1" and len(js["theta"]) == meta["n_params"]
    norm = js["normalisation"]
    x = (np.array([obs[v["name"]] for v in js["observations"]]) - norm["obs_mean"]) / np.array(
        norm["obs_std"]
    )
    h = x
    n_hidden = len([k for k in tensors if k.endswith(".weight")]) - 1
    for i in range(n_hidden):
        h = np.tanh(tensors[f"l{i}.weight"] @ h + tensors[f"l{i}.bias"])
    mean = np.clip(tensors["mu.weight"] @ h + tensors["mu.bias"], -1, 1)
    lo = np.array([v["low"] for v in js["actions"]])
    hi = np.array([v["high"] for v in js["actions"]])
    phys = lo + (mean + 1) / 2 * (hi - lo)
    first_request = {}  # what the policy asked before the safety layer's first override of each action
    for o in a["safety"]["overrides"]:
        first_request.setdefault(o["action"], o["requested"])
    served = [first_request.get(v["name"], a["setpoints"][v["name"]]) for v in js["actions"]]
    np.testing.assert_allclose(phys, served, atol=1e-4)
    assert json.loads(w.content[8 : 8 + int.from_bytes(w.content[:8], "little")])["__metadata__"]["format"]
    assert c.get("/v1/policies/pol_000000000000000000000000").status_code == 404


def test_telemetry_sustained_change_regenerates(start_service, sqlite_url, models_dir):
    # samples replayed faster than the wall clock: the arrival clock is the zone's (as for simulations)
    svc = start_service(sqlite_url, models_dir, DCOPILOT_STALENESS_CLOCK="zone")
    c = svc.client("operator")
    make_zone(c, "cz5")
    ic = svc.client("integrator")
    t0 = 1.7e9

    def samples(n: float, start: float, count: int) -> list[dict]:
        out = []
        for i in range(count):
            u = 0.3 + 0.4 * (i % 7) / 6
            out.append(
                {"timestamp": start + 60 * i, "it_power": n * (0.5 + 0.5 * u), "workload_utilisation": u}
            )
        return out

    r = ic.post("/v1/zones/cz5/telemetry", json={"samples": samples(121.0, t0, 60)})
    body = r.json()
    assert r.status_code == 200 and body["accepted"] == 60 and not body["regenerated"]
    assert abs(body["mu_estimate"] - 121.0) < 1e-6  # within the threshold of the active 120
    # a sustained change: 140 units for 20 min (not yet sustained, and mixed with the old hour in every
    # estimator window, so not yet sure either), then 90 more minutes: sure after 40, sustained 30 later
    r = ic.post("/v1/zones/cz5/telemetry", json={"samples": samples(140.0, t0 + 3600, 20)})
    assert not r.json()["regenerated"]
    r = ic.post("/v1/zones/cz5/telemetry", json={"samples": samples(140.0, t0 + 4800, 90)})
    body = r.json()
    # sure and sustained in sample time within this one post, but the change was first seen in it: it
    # must also last in arrival time (the zone's clock here), so the next post regenerates
    assert not body["regenerated"] and body["pending_since"] is not None, body
    r = ic.post("/v1/zones/cz5/telemetry", json={"samples": samples(140.0, t0 + 10200, 35)})
    body = r.json()
    assert body["regenerated"], body
    spec = body["spec"]
    assert spec["source"] == "telemetry" and abs(spec["mu"]["server_units"] - 140.0) < 3
    assert spec["psi"] == {"temperature_setpoint": 24.0} and "telemetry" in spec["reason"]
    z = c.get("/v1/zones/cz5").json()
    assert z["active_spec"]["source"] == "telemetry" and abs(z["mu_estimate"] - 140.0) < 1
    assert z["mu_estimate_status"] == "ok" and 0 <= z["mu_estimate_stderr"] < 1
    # mu omitted in a spec post -> the telemetry estimate
    r = c.post("/v1/zones/cz5/specs", json={"psi": {"temperature_setpoint": 25.0}, "reason": "warmer"})
    assert r.status_code == 201 and abs(r.json()["mu"]["server_units"] - 140.0) < 1


def test_openapi_served(shared_service):
    doc = shared_service.client(None).get("/openapi.json").json()
    for path in ("/v1/zones/{zone_id}", "/v1/zones/{zone_id}/actions", "/v1/policies/{policy_id}/weights"):
        assert path in doc["paths"]


def test_openapi_zone_id_declares_the_pattern_the_server_enforces(shared_service):
    """Every {zone_id} path parameter states the pattern; ids it refuses get 422, ids it allows do not."""
    import re

    c = shared_service.client("admin")
    doc = c.get("/openapi.json").json()
    patterns = {
        p["schema"].get("pattern")
        for path in doc["paths"].values()
        for op in path.values()
        for p in op.get("parameters", [])
        if p["name"] == "zone_id"
    }
    assert patterns == {r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
    pattern = re.compile(patterns.pop())
    for zid, ok in (("Hall1.Zone_2-a", True), ("9z", True), ("-z", False), ("_z", False), ("z z", False),
                    ("z:y", False), ("zöne", False)):  # fmt: skip
        assert bool(pattern.match(zid)) is ok, zid
        r = c.get(f"/v1/zones/{zid}")
        assert r.status_code == (404 if ok else 422), (zid, r.text)
