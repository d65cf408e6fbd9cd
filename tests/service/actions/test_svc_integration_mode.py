"""Direct or supervisory zones over HTTP: a supervisory zone's responses write the supply air and the site
loop's setpoint (not the airflow), it must be told the airflow its loop achieved, and a zone can be rewired;
a family without an airflow action cannot be supervisory."""

from __future__ import annotations

import time
from pathlib import Path

from svc_testlib import make_zone, obs_a

ROOT = Path(__file__).resolve().parents[3]


def _step(client, zone: str, t: float, **obs: float | None) -> object:
    return client.post(f"/v1/zones/{zone}/actions", json={"timestamp": t, "observation": obs_a(**obs)})


def test_a_supervisory_zone_writes_the_supply_air_and_the_loops_setpoint(start_service, sqlite_url) -> None:
    """The shipped family-a artefact: it observes its previous airflow, so the loop's must be sent."""
    svc = start_service(sqlite_url, ROOT / "models")
    op, it = svc.client("operator"), svc.client("integrator")
    r = op.put("/v1/zones/sup1", json={"family": "a", "integration": "supervisory", "spec": {
        "mu": {"server_units": 120.0}, "psi": {"temperature_setpoint": 24.0}, "reason": "site loop kept"}})  # fmt: skip
    assert r.status_code == 201, r.text
    view = r.json()
    assert view["integration"] == "supervisory"
    t = time.time()
    # the loop's achieved airflow is required: a missing key names the field and says what to send
    r = _step(it, "sup1", t)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["field"] == "observation.previous_airflow_fraction" and "achieved" in err["message"]
    r = _step(it, "sup1", t, previous_airflow_fraction=0.55)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["integration"] == "supervisory" and out["mode"] == "policy"
    assert set(out["setpoints"]) == {"supply_air_temperature_setpoint", "loop_setpoint"}
    assert out["setpoints"]["loop_setpoint"] == 24.0  # the SLA setpoint while the policy serves
    assert 12.0 <= out["setpoints"]["supply_air_temperature_setpoint"] <= 28.0
    assert "previous_airflow_fraction" not in out["derived"]  # sent, never filled in
    # 1.5 C above the 23-25 C band: the fallback at once; the loop gets the law's target, not the setpoint
    r = _step(it, "sup1", t + 900, zone_air_temperature=26.5, previous_airflow_fraction=0.9)
    out = r.json()
    assert out["mode"] == "fallback" and "sla_violation" in out["safety"]["fallback_reasons"]
    assert out["setpoints"]["loop_setpoint"] == 24.3  # setpoint - DCOPILOT_FALLBACK_TARGET_OFFSET_C (-0.3)
    assert "airflow_fraction" not in out["setpoints"]
    # a failed read-back (null) is a missing reading: refused, or the fallback with on_invalid=fallback
    body = {"timestamp": t + 1800, "observation": obs_a(previous_airflow_fraction=None)}
    r = it.post("/v1/zones/sup1/actions", json=body)
    assert r.status_code == 422 and r.json()["error"]["field"] == "observation.previous_airflow_fraction"
    r = it.post("/v1/zones/sup1/actions", json={**body, "on_invalid": "fallback"})
    assert r.status_code == 200 and "missing" in r.json()["safety"]["fallback_reasons"], r.text
    # the batch path writes the same
    step = {"zone_id": "sup1", "timestamp": t + 2700, "observation": obs_a(previous_airflow_fraction=0.5)}
    res = it.post("/v1/actions/batch", json={"steps": [step]}).json()["results"][0]
    assert "loop_setpoint" in res["setpoints"] and "airflow_fraction" not in res["setpoints"]


def test_a_zone_is_rewired_by_a_put_and_serves_the_new_wiring_at_once(shared_service) -> None:
    op, it = shared_service.client("operator"), shared_service.client("integrator")
    make_zone(op, "sup2")
    t = time.time()
    out = _step(it, "sup2", t).json()
    assert out["integration"] == "direct" and "airflow_fraction" in out["setpoints"]
    assert "loop_setpoint" not in out["setpoints"]
    r = op.put("/v1/zones/sup2", json={"family": "a", "integration": "supervisory"})
    assert r.status_code == 200 and r.json()["integration"] == "supervisory", r.text
    out = _step(it, "sup2", t + 900).json()  # the test artefact does not observe its previous airflow
    assert out["integration"] == "supervisory" and set(out["setpoints"]) == {
        "supply_air_temperature_setpoint", "loop_setpoint"}  # fmt: skip
    assert op.put("/v1/zones/sup2", json={"family": "a"}).json()["integration"] == "direct"
    out = _step(it, "sup2", t + 1800).json()
    assert "airflow_fraction" in out["setpoints"]


def test_an_unknown_integration_is_refused_naming_the_choices(shared_service) -> None:
    op = shared_service.client("operator")
    r = op.put("/v1/zones/sup3", json={"family": "a", "integration": "cascade"})
    assert r.status_code == 422
    err = r.json()["error"]
    assert err["field"] == "integration" and "direct" in err["message"] and "supervisory" in err["message"]
