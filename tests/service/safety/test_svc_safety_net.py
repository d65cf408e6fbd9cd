"""The safety net over HTTP: hand-off hysteresis, bumpless transfer, policy distrust (judged on the policy's
steps after a minimum), its probation and its re-enable, the trust state persisted in the zone row."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a

RETURN_STEPS = 3
PROBATION_S = 6 * 900.0
MIN_STEPS = 22  # more than the hand-off test's steps (its out-of-band steps would distrust it)
ENV = {  # a short dwell, a short minimum and a short probation wait keep the test to a few dozen steps
    "DCOPILOT_HANDOFF_RETURN_STEPS": str(RETURN_STEPS),
    "DCOPILOT_DISTRUST_MIN_STEPS": str(MIN_STEPS),
    "DCOPILOT_DISTRUST_PROBATION_AFTER_S": str(PROBATION_S),
    "DCOPILOT_DISTRUST_PROBATION_MIN_STEPS": "2",
    "DCOPILOT_STALENESS_CLOCK": "zone",
}


class Zone:
    """A zone stepped on a simulated 15-minute clock."""

    def __init__(self, client, zone_id: str) -> None:
        self.c, self.id, self.t = client, zone_id, time.time()

    def step(self, **obs: float) -> dict:
        self.t += 900.0
        r = self.c.post(
            f"/v1/zones/{self.id}/actions", json={"timestamp": self.t, "observation": obs_a(**obs)}
        )
        assert r.status_code == 200, r.text
        return r.json()


@pytest.fixture(scope="module")
def svc(tmp_path_factory, models_dir):
    import conftest

    d = tmp_path_factory.mktemp("net")
    s = conftest.ServiceProcess(
        f"sqlite:///{d / 'registry.db'}", models_dir, d / "service.log", **ENV
    ).start()
    yield s
    s.stop()


def test_handoff_hysteresis_and_bumpless_transfer(svc):
    make_zone(svc.client("admin"), "h1")  # setpoint 24 +- 1
    z = Zone(svc.client("integrator"), "h1")
    calm = z.step(zone_air_temperature=24.0)
    assert calm["mode"] == "policy" and calm["safety"]["controller"] == "policy"
    z.step(zone_air_temperature=25.1)  # 0.1 C out: inside the 0.2 C entry margin, the policy keeps it
    z.step(zone_air_temperature=25.15)
    noisy = z.step(zone_air_temperature=25.3)  # one step past the margin: the policy keeps it
    assert noisy["mode"] == "policy"
    back_inside = z.step(zone_air_temperature=25.1)  # and the count restarts
    assert back_inside["mode"] == "policy"
    last = z.step(zone_air_temperature=25.3)
    assert last["mode"] == "policy"
    hot = z.step(zone_air_temperature=25.35)  # the second consecutive step past it: the fallback takes over
    assert hot["mode"] == "fallback" and hot["safety"]["fallback_reasons"] == ["sla_violation"]
    assert hot["safety"]["handoff"] == {"state": "fallback", "in_band_steps": 0, "return_after_steps": 3}
    # bumpless: from the setpoints last applied, within the law's rate limits (1.5 C, 10 % of airflow range)
    prev, now = last["setpoints"], hot["setpoints"]
    assert abs(now["supply_air_temperature_setpoint"] - prev["supply_air_temperature_setpoint"]) <= 1.5 + 1e-9
    assert now["supply_air_temperature_setpoint"] < prev["supply_air_temperature_setpoint"]  # it cools
    assert abs(now["airflow_fraction"] - prev["airflow_fraction"]) <= 0.07 + 1e-9
    # back in band, but only 0.15 C inside: not yet counting
    edge = z.step(zone_air_temperature=24.85)
    assert edge["mode"] == "fallback" and edge["safety"]["fallback_reasons"] == ["recovering"]
    assert edge["safety"]["handoff"]["in_band_steps"] == 0
    for k in range(1, RETURN_STEPS):
        a = z.step(zone_air_temperature=24.2)
        assert a["mode"] == "fallback" and a["safety"]["handoff"]["in_band_steps"] == k
    back = z.step(zone_air_temperature=24.2)  # the third consecutive step inside by >= 0.3 C
    assert back["mode"] == "policy" and back["safety"]["handoff"]["state"] == "policy"
    far = z.step(zone_air_temperature=25.6)  # 0.6 C out, past the 0.5 C immediate margin: at once
    assert far["mode"] == "fallback" and far["safety"]["fallback_reasons"][0] == "sla_violation"


def _fail(z: Zone) -> list[dict]:
    """One cycle of a policy that takes the zone out of band: out at once past the margin (the step the
    policy served is judged and failed), then the fallback's dwell back in band, the policy serving the last
    step of it."""
    return [z.step(zone_air_temperature=25.6)] + [
        z.step(zone_air_temperature=24.2) for _ in range(RETURN_STEPS)
    ]


def _iso(t: float) -> str:
    from datetime import UTC, datetime

    return datetime.fromtimestamp(t, UTC).isoformat().replace("+00:00", "Z")


def test_distrust_probation_and_operator_re_enable(svc):
    admin, op, viewer = svc.client("admin"), svc.client("operator"), svc.client("viewer")
    make_zone(admin, "d1")
    z = Zone(svc.client("integrator"), "d1")
    r = op.post("/v1/zones/d1/policy-trust", json={"reason": "nothing to re-enable"})
    assert r.status_code == 409 and r.json()["error"]["field"] == "zone_id"
    first = z.step(zone_air_temperature=24.0)
    assert first["mode"] == "policy"
    steps = _fail(z)  # the policy's step failed (1 of 1 judged), the recovery dwell is not judged
    assert [a["mode"] for a in steps] == ["fallback", "fallback", "fallback", "policy"]
    assert [a["safety"]["fallback_reasons"] for a in steps[1:3]] == [["recovering"]] * 2
    assert steps[-1]["safety"]["fallback_share"] == 1.0 and not steps[-1]["safety"]["policy_distrusted"]
    while len(steps) < MIN_STEPS - 2:  # a share of 100 %, but not decided before the minimum of steps
        steps += _fail(z)
    assert not any(a["safety"]["policy_distrusted"] for a in steps)
    a = z.step(zone_air_temperature=25.6)  # step MIN_STEPS: decided, 6 of 6 judged failed: distrusted
    assert a["safety"]["policy_distrusted"] and "policy_distrusted" in a["safety"]["fallback_reasons"]
    assert a["safety"]["fallback_share"] == 1.0
    t_distrust = z.t
    view = _wait_for(
        lambda: viewer.get("/v1/zones/d1").json(), lambda v: v["policy_trust"]["state"] == "distrusted"
    )
    trust = view["policy_trust"]
    assert trust["since"] == _iso(t_distrust) and trust["probation_at"] == _iso(t_distrust + PROBATION_S)
    assert trust["probation_count"] == 0 and trust["fallback_share"] == 1.0
    assert trust["last_event"]["event"] == "distrusted" and trust["last_event"]["actor"] == "safety-layer"
    metrics = svc.client(None).get("/metrics").text
    assert 'dcopilot_zone_policy_distrusted{zone="d1"} 1.0' in metrics
    # in band: still on the fallback until the probation time ...
    for _ in range(int(PROBATION_S / 900) - 1):
        a = z.step(zone_air_temperature=24.0)
        assert a["mode"] == "fallback" and "policy_distrusted" in a["safety"]["fallback_reasons"]
    a = z.step(zone_air_temperature=24.0)  # ... then the policy is retried on probation
    assert a["mode"] == "policy" and not a["safety"]["policy_distrusted"]
    t_probation = z.t
    view = _wait_for(
        lambda: viewer.get("/v1/zones/d1").json(), lambda v: v["policy_trust"]["state"] == "probation"
    )
    assert view["policy_trust"]["since"] == _iso(t_probation) and view["policy_trust"]["probation_at"] is None
    # it fails again (2 judged steps on probation): distrusted, the wait doubled, one failed probation
    _fail(z)
    steps = _fail(z)
    assert steps[0]["safety"]["policy_distrusted"]
    t_again = z.t - RETURN_STEPS * 900.0
    view = _wait_for(
        lambda: viewer.get("/v1/zones/d1/policy-trust").json(), lambda v: v["state"] == "distrusted"
    )
    assert view["probation_at"] == _iso(t_again + 2 * PROBATION_S) and view["probation_count"] == 1
    assert [e["event"] for e in view["events"]] == ["distrusted", "probation", "distrusted"]
    # roles and the required reason
    assert viewer.post("/v1/zones/d1/policy-trust", json={"reason": "looks fine"}).status_code == 403
    assert (
        svc.client("integrator").post("/v1/zones/d1/policy-trust", json={"reason": "ok"}).status_code == 403
    )
    missing = op.post("/v1/zones/d1/policy-trust", json={})
    assert missing.status_code == 422 and "reason" in missing.json()["error"]["field"]
    assert op.post("/v1/zones/nope/policy-trust", json={"reason": "checked"}).status_code == 404
    ok = op.post("/v1/zones/d1/policy-trust", json={"reason": "coil valve repaired"})
    assert ok.status_code == 200, ok.text
    body = ok.json()
    assert body["state"] == "trusted" and body["probation_count"] == 0 and body["probation_at"] is None
    assert [e["event"] for e in body["events"]][:2] == ["re_enabled", "distrusted"]
    assert body["events"][0]["reason"] == "coil valve repaired" and body["events"][0]["actor"]
    a = z.step(zone_air_temperature=24.0)  # the served process saw the new version: the policy is back
    assert a["mode"] == "policy" and not a["safety"]["policy_distrusted"]
    assert a["safety"]["fallback_share"] == 0.0  # the rolling share restarted
    assert viewer.get("/v1/zones/d1/policy-trust").json()["state"] == "trusted"


def test_new_spec_revision_clears_distrust(svc):
    admin = svc.client("admin")
    make_zone(admin, "d2")
    z = Zone(svc.client("integrator"), "d2")
    z.step(zone_air_temperature=24.0)
    for _ in range(MIN_STEPS // 4 + 1):  # past the minimum of steps
        _fail(z)
    _wait_for(lambda: admin.get("/v1/zones/d2").json(), lambda v: v["policy_trust"]["state"] == "distrusted")
    r = admin.post("/v1/zones/d2/specs", json={"psi": {"temperature_setpoint": 25.0}, "reason": "new band"})
    assert r.status_code in (200, 201), r.text
    trust = admin.get("/v1/zones/d2/policy-trust").json()
    assert trust["state"] == "trusted" and trust["events"][0]["event"] == "cleared_by_spec"
    a = z.step(zone_air_temperature=25.0)
    assert a["mode"] == "policy" and not a["safety"]["policy_distrusted"]


def _wait_for(get, ok, timeout_s: float = 5.0):
    """The distrust flag is written off the step path (the step recorder's thread): poll for it."""
    deadline = time.monotonic() + timeout_s
    while True:
        v = get()
        if ok(v) or time.monotonic() > deadline:
            return v
        time.sleep(0.05)
