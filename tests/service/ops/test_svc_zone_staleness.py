"""A silent BMS is noticed: the last-step age in /metrics and the zone view, a stale state after
DCOPILOT_ZONE_STALE_AFTER_S, dcopilot_zone_sla_ok dropping to 0, kept across a restart."""

from __future__ import annotations

import time

import pytest
from prometheus_client import CollectorRegistry
from prometheus_client.parser import text_string_to_metric_families
from svc_testlib import make_zone, obs_a, postgres_url

from service.metrics import OTHER_ZONE, ZoneLastSteps

STALE_S = 2.0


def _samples(c) -> dict[tuple[str, tuple], float]:
    out = {}
    for fam in text_string_to_metric_families(c.get("/metrics").text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def _zone(zone: str) -> tuple:
    return (("zone", zone),)


def test_age_and_sla_ok_are_computed_at_scrape_time() -> None:
    now = [1000.0]
    last = ZoneLastSteps(1800.0, clock=lambda: now[0])
    reg = CollectorRegistry()
    reg.register(last)
    last.seen("z1", 1000.0, True)
    last.seen("z2", 990.0, False)
    last.seen("z3", 995.0, None)  # no band judged: no sla_ok series, but an age
    now[0] = 1010.0
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z1"}) == 10.0
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z3"}) == 15.0
    assert reg.get_sample_value("dcopilot_zone_sla_ok", {"zone": "z1"}) == 1.0
    assert reg.get_sample_value("dcopilot_zone_sla_ok", {"zone": "z2"}) == 0.0
    assert reg.get_sample_value("dcopilot_zone_sla_ok", {"zone": "z3"}) is None
    assert reg.get_sample_value("dcopilot_stale_after_seconds") == 1800.0
    # nobody sets anything: the next scrape 1,801 s later sees the age grow and the in-band zone drop to 0
    now[0] = 2801.0
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z1"}) == 1801.0
    assert reg.get_sample_value("dcopilot_zone_sla_ok", {"zone": "z1"}) == 0.0
    # a step with no band judged keeps the previous state; an older time (a seed) never moves it back
    last.seen("z1", 2800.0, None)
    last.seen("z1", 100.0, False)
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z1"}) == 1.0
    assert reg.get_sample_value("dcopilot_zone_sla_ok", {"zone": "z1"}) == 1.0
    # zones the process no longer holds (archived) are not exported; _other always is
    last.seen(OTHER_ZONE, 2000.0, True)
    last.live = lambda zone: zone == "z2"
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z1"}) is None
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": "z2"}) == 1811.0
    assert reg.get_sample_value("dcopilot_zone_last_step_age_seconds", {"zone": OTHER_ZONE}) == 801.0


def _wait_for_step(c, zone: str) -> dict:
    for _ in range(200):
        sla = c.get(f"/v1/zones/{zone}").json()["sla"]
        if sla["last_step_received_at"] is not None:
            return sla
        time.sleep(0.02)
    raise AssertionError("the step record was never written")


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_a_silent_zone_turns_stale_in_the_view_and_metrics_and_stays_so_across_a_restart(
    start_service, sqlite_url, models_dir, backend
) -> None:
    env = {"DCOPILOT_ZONE_STALE_AFTER_S": str(STALE_S)}
    svc = start_service(sqlite_url if backend == "sqlite" else postgres_url(), models_dir, **env)
    admin, ic, anon = svc.client("admin"), svc.client("integrator"), svc.client(None)
    make_zone(admin, "s1")
    make_zone(admin, "s2")
    assert admin.get("/v1/zones/s1").json()["sla"] == {
        "state": "unknown", "temperature_violation": None, "humidity_violation": None, "mode": None,
        "last_step_at": None, "last_step_received_at": None, "last_step_age_s": None, "stale_after_s": STALE_S,
    }  # fmt: skip
    t_sent = time.time()
    r = ic.post("/v1/zones/s1/actions", json={"timestamp": t_sent, "observation": obs_a()})
    assert r.status_code == 200 and r.json()["sla"]["ok"] is True, r.text
    sla = _wait_for_step(admin, "s1")
    received = time.time()
    assert sla["state"] == "ok" and 0 <= sla["last_step_age_s"] < STALE_S
    m = _samples(anon)
    assert 0 <= m[("dcopilot_zone_last_step_age_seconds", _zone("s1"))] < STALE_S
    assert m[("dcopilot_zone_sla_ok", _zone("s1"))] == 1.0
    assert m[("dcopilot_stale_after_seconds", ())] == STALE_S
    assert ("dcopilot_zone_last_step_age_seconds", _zone("s2")) not in m  # no step yet: no age

    # the BMS goes silent: nothing is posted, the scrape and the view see the age pass the threshold
    time.sleep(max(0.0, received + STALE_S + 0.3 - time.time()))
    sla = admin.get("/v1/zones/s1").json()["sla"]
    assert sla["state"] == "stale" and sla["last_step_age_s"] > STALE_S
    assert sla["temperature_violation"] == 0.0 and sla["mode"] == "policy"  # the last step's, still shown
    listed = {z["id"]: z["sla"]["state"] for z in admin.get("/v1/zones").json()["zones"]}
    assert listed == {"s1": "stale", "s2": "unknown"}
    m = _samples(anon)
    assert m[("dcopilot_zone_last_step_age_seconds", _zone("s1"))] > STALE_S
    assert m[("dcopilot_zone_sla_ok", _zone("s1"))] == 0.0

    # a restart: the age starts from the stored step, it does not vanish or reset
    svc.stop()
    svc.start()
    m = _samples(anon)
    age = m[("dcopilot_zone_last_step_age_seconds", _zone("s1"))]
    assert age >= time.time() - received - 0.5 and age > STALE_S
    assert m[("dcopilot_zone_sla_ok", _zone("s1"))] == 0.0

    # the BMS is back: in band and fresh again
    r = ic.post("/v1/zones/s1/actions", json={"timestamp": time.time(), "observation": obs_a()})
    assert r.status_code == 200, r.text
    m = _samples(anon)
    assert m[("dcopilot_zone_sla_ok", _zone("s1"))] == 1.0
    assert m[("dcopilot_zone_last_step_age_seconds", _zone("s1"))] < STALE_S
    # an archived zone's series go with it (the cache drops it)
    assert admin.delete("/v1/zones/s1", params={"reason": "hall closed"}).status_code == 200
    m = _samples(anon)
    assert ("dcopilot_zone_last_step_age_seconds", _zone("s1")) not in m
