"""Operator steps over HTTP: spec preview (writes nothing), rollback as a new revision, the step history,
and the offline Swagger UI assets."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a


@pytest.fixture(scope="module")
def svc(shared_service):
    op = shared_service.client("operator")
    make_zone(op, "opz")  # revision 1: setpoint 24
    for sp, why in ((25.0, "summer campaign"), (26.0, "try warmer")):
        r = op.post("/v1/zones/opz/specs", json={"psi": {"temperature_setpoint": sp}, "reason": why})
        assert r.status_code == 201, r.text
    return shared_service


def _state(c) -> tuple[int, int]:
    z = c.get("/v1/zones/opz").json()
    return z["version"], len(c.get("/v1/zones/opz/specs").json()["specs"])


def test_preview_validates_diffs_and_writes_nothing(svc):
    op = svc.client("operator")
    before = _state(op)
    r = op.post("/v1/zones/opz/specs/preview", json={"psi": {"temperature_setpoint": 23.5}})
    assert r.status_code == 200, r.text
    p = r.json()
    assert p["active_revision"] == 3 and p["accepted"] and p["inside_envelope"] and p["refusal"] is None
    assert p["psi"] == {"temperature_setpoint": 23.5} and p["mu"] == {"server_units": 120.0}
    assert p["mu_source"] == "active_spec"
    assert p["changes"] == [
        {"section": "psi", "name": "temperature_setpoint", "unit": "C", "active": 26.0, "proposed": 23.5}
    ]
    assert p["policy_output"] is None  # no recorded step yet
    # after a served step: both policies on that observation; the active one's is what was served
    ic = svc.client("integrator")
    served = ic.post(
        "/v1/zones/opz/actions",
        json={"timestamp": time.time(), "observation": obs_a(zone_air_temperature=26.0)},
    ).json()
    assert served["mode"] == "policy", served
    # what the policy asked before the safety layer's clamps and rate limits (a first step is rate-limited
    # from what the plant runs now)
    requested = dict(served["setpoints"]) | {
        o["action"]: o["requested"] for o in served["safety"]["overrides"]
    }
    deadline = time.monotonic() + 5
    while not svc.client("viewer").get("/v1/zones/opz/history").json()["steps"]:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    out = op.post("/v1/zones/opz/specs/preview", json={"psi": {"temperature_setpoint": 23.5}}).json()[
        "policy_output"
    ]
    assert out["t"] == served["timestamp"] and out["active"] == pytest.approx(requested, abs=1e-9)
    assert set(out["proposed"]) == set(served["setpoints"]) and out["proposed"] != out["active"]
    same = op.post("/v1/zones/opz/specs/preview", json={"psi": {"temperature_setpoint": 26.0}}).json()
    assert same["changes"] == [] and same["policy_output"]["proposed"] == same["policy_output"]["active"]
    # outside the envelope: the verdict a post would get, still nothing written
    r = op.post("/v1/zones/opz/specs/preview", json={"mu": {"server_units": 170}})
    p = r.json()
    assert r.status_code == 200 and not p["accepted"] and not p["inside_envelope"]
    assert p["envelope_violations"][0].startswith("mu.server_units=170") and "[100, 150]" in p["refusal"]
    assert [c["name"] for c in p["changes"]] == ["server_units"]
    p = op.post(
        "/v1/zones/opz/specs/preview", json={"mu": {"server_units": 170}, "allow_extrapolation": True}
    )
    assert p.json()["accepted"] and p.json()["refusal"] is None
    assert _state(op) == before
    # bad names are the same 422 a post gives; a viewer may not preview
    r = op.post("/v1/zones/opz/specs/preview", json={"psi": {"temp": 24}})
    assert r.status_code == 422 and r.json()["error"]["field"] == "psi.temp"
    r = svc.client("viewer").post("/v1/zones/opz/specs/preview", json={"psi": {"temperature_setpoint": 24}})
    assert r.status_code == 403 and "viewer" in r.json()["error"]["message"]


def test_rollback_is_a_new_revision_with_its_own_actor_and_reason(svc):
    op, admin = svc.client("operator"), svc.client("admin")
    revs = {s["revision"]: s for s in op.get("/v1/zones/opz/specs").json()["specs"]}
    r = svc.client("viewer").post("/v1/zones/opz/specs/1/rollback", json={"reason": "x"})
    assert r.status_code == 403 and r.json()["error"]["code"] == "forbidden"
    r = admin.post("/v1/zones/opz/specs/1/rollback", json={"reason": "  back to commissioning  "})
    assert r.status_code == 201, r.text
    new = r.json()
    assert new["revision"] == 4 and new["rollback_of"] == 1 and new["active"]
    assert new["actor"].startswith("env:admin") and new["reason"] == "back to commissioning"
    assert new["psi"] == revs[1]["psi"] and new["mu"] == revs[1]["mu"]
    # same spec on the same artefact -> the same content-addressed policy, now served
    assert new["policy_id"] == revs[1]["policy_id"]
    a = svc.client("integrator").post(
        "/v1/zones/opz/actions", json={"timestamp": time.time(), "observation": obs_a()}
    )
    assert a.json()["spec_id"] == new["spec_id"] and a.json()["policy_id"] == revs[1]["policy_id"]
    # history is kept: revisions 1-3 unchanged, 3 no longer active
    after = {s["revision"]: s for s in op.get("/v1/zones/opz/specs").json()["specs"]}
    assert (
        sorted(after) == [1, 2, 3, 4] and not after[3]["active"] and after[2]["reason"] == "summer campaign"
    )
    assert after[1]["rollback_of"] is None
    r = op.post("/v1/zones/opz/specs/4/rollback", json={"reason": "again"})
    assert r.status_code == 409 and "already" in r.json()["error"]["message"]


def test_history_records_each_step_in_order_and_pages(svc):
    ic, viewer = svc.client("integrator"), svc.client("viewer")
    make_zone(svc.client("operator"), "hz")
    t0 = 1.7e9
    served = []
    for i in range(5):
        body = {"timestamp": t0 + 900 * i, "observation": obs_a(zone_air_temperature=24.0 + 0.5 * i)}
        served.append(ic.post("/v1/zones/hz/actions", json=body, params={}).json())
    deadline = time.monotonic() + 5
    while True:
        h = viewer.get("/v1/zones/hz/history").json()
        if len(h["steps"]) == 5 or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    steps = h["steps"]
    assert [s["t"] for s in steps] == [t0 + 900 * i for i in range(5)] and h["next_after"] is None
    assert [s["observation"]["zone_air_temperature"] for s in steps] == [24.0, 24.5, 25.0, 25.5, 26.0]
    for s, a in zip(steps, served, strict=True):
        assert s["setpoints"] == a["setpoints"] and s["mode"] == a["mode"] and s["spec_id"] == a["spec_id"]
        assert s["fallback_reasons"] == a["safety"]["fallback_reasons"]
    # band 24 +- 1: 25.5 and 26.0 are 0.5 and 1.0 C outside it
    assert [s["temperature_violation"] for s in steps] == pytest.approx([0, 0, 0, 0.5, 1.0])
    assert steps[0]["time"].startswith("2023-11-14T22:13:20")
    # time window (ISO and epoch) and paging
    # half-open [from, to): the step at `to` (t0 + 3600, 23:13:20) belongs to the next window
    win = viewer.get("/v1/zones/hz/history", params={"from": t0 + 900, "to": "2023-11-14T23:13:20Z"}).json()
    assert [s["t"] for s in win["steps"]] == [t0 + 900, t0 + 1800, t0 + 2700]
    p1 = viewer.get("/v1/zones/hz/history", params={"limit": 2}).json()
    p2 = viewer.get("/v1/zones/hz/history", params={"limit": 2, "after": p1["next_after"]}).json()
    assert [s["t"] for s in p1["steps"] + p2["steps"]] == [s["t"] for s in steps[:4]]
    r = viewer.get("/v1/zones/hz/history", params={"from": t0 + 900, "to": t0})
    assert r.status_code == 422 and r.json()["error"]["field"] == "to"
    r = viewer.get("/v1/zones/hz/history", params={"from": t0 * 1000})  # the service's one timestamp rule
    assert r.status_code == 422 and r.json()["error"]["field"] == "from" and "milliseconds" in r.text
    r = viewer.get("/v1/zones/hz/history", params={"from": "2023-11-14T22:28:20"})
    assert r.status_code == 422 and "UTC offset" in r.text
    assert viewer.get("/v1/zones/nosuch/history").status_code == 404


def test_swagger_ui_is_served_from_the_package(svc):
    anon = svc.client(None)
    html = anon.get("/docs").text
    assert "/console/static/vendor/swagger-ui/swagger-ui-bundle.js" in html and "cdn" not in html.lower()
    js = anon.get("/console/static/vendor/swagger-ui/swagger-ui-bundle.js")
    css = anon.get("/console/static/vendor/swagger-ui/swagger-ui.css")
    assert (
        js.status_code == 200 and len(js.content) > 1_000_000 and "javascript" in js.headers["content-type"]
    )
    assert css.status_code == 200 and css.headers["content-type"].startswith("text/css")
    assert anon.get("/redoc").status_code == 404  # ReDoc would load from a CDN: not offered


def test_me_and_key_list(svc):
    from conftest import KEYS

    me = svc.client("viewer").get("/v1/me").json()
    assert me["role"] == "viewer" and me["permissions"] == ["read"] and me["name"].startswith("env:")
    assert svc.client("operator").get("/v1/me").json()["permissions"] == ["read", "specs", "weights"]
    r = svc.client("operator").get("/v1/keys")
    assert r.status_code == 403 and "a key with the role admin may." in r.json()["error"]["message"]
    r = svc.client("admin").get("/v1/keys")
    keys = r.json()["keys"]
    assert r.status_code == 200 and sorted(k["role"] for k in keys) == sorted(KEYS)
    assert all(k["source"] == "environment" and k["key_prefix"] is None for k in keys)
    assert not any(secret in r.text for secret in KEYS.values())
