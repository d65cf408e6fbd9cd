"""The batch action endpoint over HTTP: each step served as the single-step endpoint serves it, bad steps
answered in place, the envelope checked as a whole, the same roles."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a


def test_batch_serves_each_step_like_the_single_endpoint(shared_service) -> None:
    c = shared_service.client("admin")
    for z in ("bt1", "bt2", "bt1-twin", "bt2-twin"):
        make_zone(c, z)
    t = time.time()
    steps = [
        {"zone_id": "bt1", "timestamp": t, "observation": obs_a(zone_air_temperature=24.5)},
        {"zone_id": "no-such-zone", "timestamp": t, "observation": obs_a()},
        {"zone_id": "bt2", "timestamp": t, "observation": obs_a(it_power=120.0)},
    ]
    r = c.post("/v1/actions/batch", json={"steps": steps})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["served"] == 2 and body["failed"] == 1
    one, missing, two = body["results"]
    assert missing["status"] == 404 and missing["error"]["code"] == "not_found"
    for got, twin, step in ((one, "bt1-twin", steps[0]), (two, "bt2-twin", steps[2])):
        single = c.post(f"/v1/zones/{twin}/actions", json={k: v for k, v in step.items() if k != "zone_id"})
        assert single.status_code == 200
        assert got["setpoints"] == single.json()["setpoints"] and got["mode"] == single.json()["mode"]


def test_bad_steps_are_answered_in_place(shared_service) -> None:
    c = shared_service.client("integrator")
    make_zone(shared_service.client("operator"), "bt3")
    t = time.time()
    steps = [
        {"zone_id": "bt3", "timestamp": t, "observation": obs_a()},
        {"zone_id": "bt3", "timestamp": t * 1000, "observation": obs_a()},
        {"zone_id": "bt3", "timestamp": t, "observation": obs_a(zone_air_temperature=99.0)},
    ]
    body = c.post("/v1/actions/batch", json={"steps": steps}).json()
    ok, ms, out_of_range = body["results"]
    assert ok["zone_id"] == "bt3" and ok["mode"] in ("policy", "fallback")
    assert ms["status"] == 422 and ms["error"]["field"] == "steps.1.timestamp"
    assert "looks like milliseconds" in ms["error"]["message"]
    assert (
        out_of_range["status"] == 422 and out_of_range["error"]["field"] == "observation.zone_air_temperature"
    )
    assert body["served"] == 1 and body["failed"] == 2


@pytest.mark.parametrize(
    ("payload", "field"),
    [({"steps": []}, "steps"), ({"steps": [{}] * 1001}, "steps"), ({"step": []}, "steps"), ("[]", None)],
)
def test_the_envelope_is_checked_as_a_whole(shared_service, payload, field) -> None:
    c = shared_service.client("integrator")
    r = (
        c.post("/v1/actions/batch", json=payload)
        if isinstance(payload, dict)
        else c.post("/v1/actions/batch", content=payload, headers={"content-type": "application/json"})
    )
    assert r.status_code == 422 and r.json()["error"]["code"] == "invalid_request", r.text
    if field:
        assert r.json()["error"]["field"].startswith(field)


def test_batch_roles(shared_service) -> None:
    body = {"steps": [{"zone_id": "bt1", "timestamp": time.time(), "observation": obs_a()}]}
    assert shared_service.client("viewer").post("/v1/actions/batch", json=body).status_code == 403
    assert shared_service.client(None).post("/v1/actions/batch", json=body).status_code == 401
