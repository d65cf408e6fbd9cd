"""Rollback over HTTP: the preview (what it would activate, against the active revision and the mu
estimate), a repeat is 409, and concurrent rollbacks from two processes make one revision (SQLite and
PostgreSQL)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import create_engine, update
from svc_testlib import make_zone, postgres_url

from service.db.models import Zone


def _zone_with_two_revisions(c, zone: str) -> None:
    make_zone(c, zone)  # r1: 120 servers, setpoint 24
    r = c.post(
        f"/v1/zones/{zone}/specs",
        json={"mu": {"server_units": 140.0}, "psi": {"temperature_setpoint": 25.0}, "reason": "grown"},
    )
    assert r.status_code == 201, r.text


def test_rollback_preview_shows_mu_against_the_estimate_and_writes_nothing(service, sqlite_url):
    op = service.client("operator")
    _zone_with_two_revisions(op, "rbp")
    engine = create_engine(sqlite_url)
    with engine.begin() as conn:  # the telemetry estimate a BMS's power readings gave
        conn.execute(
            update(Zone)
            .where(Zone.id == "rbp")
            .values(mu_estimate=145.0, mu_estimate_stderr=2.5, mu_estimate_status="ok")
        )
    engine.dispose()
    r = op.post("/v1/zones/rbp/specs/1/rollback/preview")
    assert r.status_code == 200, r.text
    p = r.json()
    assert (p["revision"], p["active_revision"], p["accepted"], p["already_active"]) == (1, 2, True, False)
    assert p["mu"] == {"server_units": 120.0} and p["psi"] == {"temperature_setpoint": 24.0}
    assert {(c["name"], c["active"], c["proposed"]) for c in p["changes"]} == {
        ("server_units", 140.0, 120.0),
        ("temperature_setpoint", 25.0, 24.0),
    }
    est = p["mu_estimate"]
    assert (est["estimate"], est["stderr"], est["rollback"], est["difference"]) == (145.0, 2.5, 120.0, -25.0)
    assert len(op.get("/v1/zones/rbp/specs").json()["specs"]) == 2  # nothing written
    # the active revision itself: the preview says a rollback would be refused, and why
    p = op.post("/v1/zones/rbp/specs/2/rollback/preview", json={}).json()
    assert p["already_active"] and not p["accepted"] and "already the active revision" in p["refusal"]
    r = service.client("viewer").post("/v1/zones/rbp/specs/1/rollback/preview")
    assert r.status_code == 403
    r = op.post("/v1/zones/rbp/specs/9/rollback/preview")
    assert r.status_code == 404 and r.json()["error"]["field"] == "revision"


def test_a_repeated_rollback_is_409(service):
    op = service.client("operator")
    _zone_with_two_revisions(op, "rbr")
    r = op.post("/v1/zones/rbr/specs/1/rollback", json={"reason": "back"})
    assert r.status_code == 201 and r.json()["revision"] == 3, r.text
    r = op.post("/v1/zones/rbr/specs/1/rollback", json={"reason": "back again"})
    assert r.status_code == 409, r.text
    assert r.json()["error"] == {
        "code": "conflict",
        "message": "revision 1's spec is already active in zone 'rbr' (revision 3, by env:operator); "
        "nothing to roll back",
        "field": "revision",
    }
    assert [s["revision"] for s in op.get("/v1/zones/rbr/specs").json()["specs"]] == [3, 2, 1]
    # going back to r2 is a change again
    assert op.post("/v1/zones/rbr/specs/2/rollback", json={"reason": "forward"}).status_code == 201


def _concurrent(start_service, url: str, models_dir) -> None:
    a = start_service(url, models_dir)
    b = start_service(url, models_dir)
    _zone_with_two_revisions(a.client("operator"), "rbc")
    clients = [svc.client("operator") for svc in (a, b) for _ in range(5)]

    def roll(c) -> int:
        return c.post("/v1/zones/rbc/specs/1/rollback", json={"reason": "concurrent"}).status_code

    with ThreadPoolExecutor(len(clients)) as pool:
        codes = sorted(pool.map(roll, clients))
    assert codes == [201] + [409] * 9, codes
    specs = a.client("viewer").get("/v1/zones/rbc/specs").json()["specs"]
    assert [(s["revision"], s["rollback_of"]) for s in specs] == [(3, 1), (2, None), (1, None)]


def test_concurrent_rollbacks_from_two_processes_make_one_revision_sqlite(
    start_service, sqlite_url, models_dir
):
    _concurrent(start_service, sqlite_url, models_dir)


@pytest.mark.postgres
def test_concurrent_rollbacks_from_two_processes_make_one_revision_postgres(start_service, models_dir):
    _concurrent(start_service, postgres_url(), models_dir)
