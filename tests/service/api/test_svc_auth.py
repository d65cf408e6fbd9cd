"""Authentication and roles: 401 without/with an unknown key, 403 for the wrong role, DB-stored keys."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import httpx
import pytest
from conftest import ROOT
from svc_testlib import make_zone, obs_a

READ = [("get", "/v1/families", None), ("get", "/v1/zones", None), ("get", "/v1/zones/az", None)]
SPECS = [
    ("put", "/v1/zones/az", {"family": "a"}),
    (
        "post",
        "/v1/zones/az/specs",
        {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "role matrix"},
    ),
]
CONTROL = [
    (
        "post",
        "/v1/zones/az/telemetry",
        {"samples": [{"timestamp": 1.7e9, "it_power": 90, "workload_utilisation": 0.5}]},
    ),
    ("post", "/v1/zones/az/actions", {"timestamp": time.time(), "observation": obs_a()}),
]
ALLOWED = {"viewer": {"read"}, "integrator": {"read", "control"}, "operator": {"read", "specs"}}


@pytest.fixture(scope="module")
def svc(shared_service):
    make_zone(shared_service.client("admin"), "az")
    return shared_service


@pytest.mark.parametrize("role", ["viewer", "integrator", "operator"])
def test_role_matrix(svc, role):
    c = svc.client(role)
    for group, calls in (("read", READ), ("specs", SPECS), ("control", CONTROL)):
        for method, path, body in calls:
            r = c.request(method.upper(), path, json=body)
            if group in ALLOWED[role]:
                assert r.status_code < 400, (role, path, r.text)
            else:
                assert r.status_code == 403, (role, path, r.text)
                err = r.json()["error"]
                assert err["code"] == "forbidden" and role in err["message"]


def test_missing_and_unknown_key(svc):
    anon = svc.client(None)
    for method, path, body in READ + SPECS + CONTROL:
        r = anon.request(method.upper(), path, json=body)
        assert r.status_code == 401 and r.json()["error"]["code"] == "unauthorized", path
        assert r.headers["www-authenticate"] == "Bearer"
    r = httpx.get(svc.url + "/v1/zones", headers={"X-API-Key": "not-a-key-at-all-000"})
    assert r.status_code == 401 and "unknown" in r.json()["error"]["message"]
    r = httpx.get(svc.url + "/v1/zones", headers={"X-API-Key": "view-test-key-0123456789"})
    assert r.status_code == 200  # the X-API-Key header works as well as the bearer token


def test_db_key_from_cli_and_closed_open_endpoints(start_service, sqlite_url, models_dir):
    env = {**os.environ, "DCOPILOT_DATABASE_URL": sqlite_url}
    out = subprocess.run(
        [sys.executable, "-m", "service", "create-key", "--role", "integrator", "--name", "bms"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    key = out.stdout.strip()
    svc = start_service(sqlite_url, models_dir, DCOPILOT_OPEN_METRICS="false", DCOPILOT_API_KEYS="")
    h = {"Authorization": f"Bearer {key}"}
    assert httpx.get(svc.url + "/v1/families", headers=h).status_code == 200
    assert httpx.put(svc.url + "/v1/zones/q", json={"family": "a"}, headers=h).status_code == 403
    assert httpx.get(svc.url + "/metrics").status_code == 401
    assert httpx.get(svc.url + "/metrics", headers=h).status_code == 200
    assert httpx.get(svc.url + "/healthz").status_code == 200
    from sqlalchemy import create_engine, text

    with create_engine(sqlite_url).connect() as conn:
        stored = conn.execute(text("SELECT key_hash FROM api_keys")).scalars().all()
    assert key not in stored and len(stored[0]) == 64  # only the sha256 is stored
