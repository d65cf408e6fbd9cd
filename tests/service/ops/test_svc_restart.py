"""Restart recovery and several processes sharing one database (SQLite file and PostgreSQL)."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a, postgres_url


def act(c, zone: str) -> dict:
    r = c.post(f"/v1/zones/{zone}/actions", json={"timestamp": time.time(), "observation": obs_a()})
    assert r.status_code == 200, r.text
    return r.json()


def test_restart_restores_active_policies(start_service, sqlite_url, models_dir):
    svc = start_service(sqlite_url, models_dir)
    admin = svc.client("admin")
    for z, sp in (("r1", 23.0), ("r2", 26.0)):
        make_zone(admin, z)
        admin.post(
            f"/v1/zones/{z}/specs", json={"psi": {"temperature_setpoint": sp}, "reason": "restart test"}
        )
    before = {z: act(svc.client("integrator"), z) for z in ("r1", "r2")}
    svc.stop()
    svc2 = start_service(sqlite_url, models_dir)
    m = svc2.client(None).get("/metrics").text
    assert 'dcopilot_policy_cache_reloads_total{reason="startup"} 2.0' in m
    for z, a in before.items():
        after = act(svc2.client("integrator"), z)
        assert after["policy_id"] == a["policy_id"] and after["spec_id"] == a["spec_id"]
        assert after["setpoints"] == pytest.approx(a["setpoints"], abs=1e-9)
        zone = svc2.client("viewer").get(f"/v1/zones/{z}").json()
        # the step records survived: r1 (setpoint 23) is in band at 24 C, r2 (setpoint 26) is not
        assert zone["active_spec"]["revision"] == 2
        assert zone["sla"]["state"] == ("ok" if z == "r1" else "violating")


def _shared(start_service, url, models_dir) -> None:
    a = start_service(url, models_dir)
    b = start_service(url, models_dir)
    make_zone(a.client("admin"), "mp")
    for sp in (23.0, 25.5, 22.5):
        ib = b.client("integrator")
        act(ib, "mp")  # b has the zone cached
        r = a.client("operator").post(
            "/v1/zones/mp/specs", json={"psi": {"temperature_setpoint": sp}, "reason": "restart test"}
        )
        new_policy = r.json()["policy_id"]
        t0 = time.monotonic()
        while act(ib, "mp")["policy_id"] != new_policy:
            assert time.monotonic() - t0 < 1.0, "process b did not serve the new spec within 1 s"
            time.sleep(0.02)
    assert b.client("viewer").get("/v1/zones/mp").json()["active_spec"]["psi"] == {
        "temperature_setpoint": 22.5
    }


def test_two_processes_sqlite(start_service, sqlite_url, models_dir):
    _shared(start_service, sqlite_url, models_dir)


@pytest.mark.postgres
def test_two_processes_postgres(start_service, models_dir):
    _shared(start_service, postgres_url(), models_dir)


@pytest.mark.postgres
def test_restart_postgres(start_service, models_dir):
    url = postgres_url()
    svc = start_service(url, models_dir)
    make_zone(svc.client("admin"), "pr")
    a = act(svc.client("integrator"), "pr")
    svc.stop()
    svc2 = start_service(url, models_dir)
    assert act(svc2.client("integrator"), "pr")["policy_id"] == a["policy_id"]
