"""A BMS integrator's view over HTTP: derived time of day and forecast, units, Fahrenheit errors, setpoint
validity, key and role messages, upper-case zone ids, archiving, KPIs equal to the history's sums, CSV,
and the BMS point list."""

from __future__ import annotations

import csv
import io
import math
import time
from datetime import UTC, datetime

import pytest
from conftest import KEYS, ServiceProcess
from sqlalchemy import create_engine, text
from svc_testlib import make_zone, obs_a

T0 = datetime(2026, 6, 1, 0, 0, tzinfo=UTC).timestamp()  # 00:00 UTC = 08:00 in Singapore (UTC+8)
TOD = ("time_of_day_sin", "time_of_day_cos")


@pytest.fixture(scope="module")
def svc(tmp_path_factory, models_dir):
    d = tmp_path_factory.mktemp("integrator")
    # the zone clock judges staleness, so the tests can post steps at chosen (past) times
    svc = ServiceProcess(f"sqlite:///{d / 'registry.db'}", models_dir, d / "service.log",
                         DCOPILOT_STALENESS_CLOCK="zone").start()  # fmt: skip
    yield svc
    svc.stop()


def _act(c, zone: str, t: float, obs: dict, **extra) -> dict:
    r = c.post(f"/v1/zones/{zone}/actions", json={"timestamp": t, "observation": obs, **extra})
    assert r.status_code == 200, r.text
    return r.json()


def _wait_steps(c, zone: str, n: int) -> None:
    deadline = time.monotonic() + 10
    while len(c.get(f"/v1/zones/{zone}/history", params={"limit": 5000}).json()["steps"]) < n:
        assert time.monotonic() < deadline, "step records were not written"
        time.sleep(0.1)


def test_time_of_day_from_the_zone_time_zone_and_the_forecast_default(svc):
    op, it = svc.client("operator"), svc.client("integrator")
    r = op.put("/v1/zones/sg1", json={"family": "a", "time_zone": "Asia/Singapore",
                                      "spec": {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24},
                                               "reason": "commissioning"}})  # fmt: skip
    assert r.status_code == 201 and r.json()["time_zone"] == "Asia/Singapore"
    bare = {k: v for k, v in obs_a().items() if k not in (*TOD, "workload_next")}
    out = _act(it, "sg1", T0, bare)
    # 08:00 local: angle 2 pi 8 / 24
    assert out["derived"]["time_of_day_sin"] == pytest.approx(math.sin(2 * math.pi * 8 / 24), abs=1e-12)
    assert out["derived"]["time_of_day_cos"] == pytest.approx(math.cos(2 * math.pi * 8 / 24), abs=1e-12)
    assert out["derived"]["workload_next"] == bare["workload_utilisation"]
    assert out["valid_until"] == T0 + 1800.0
    # the first step of a twin zone with the derived values sent explicitly gives the same setpoints (each
    # comparison is a zone's first step: the safety layer's rate limits depend on the step before)
    spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "commissioning"}
    for zid, tz in (("sg2", "Asia/Singapore"), ("sg3", "Asia/Singapore"), ("utc1", "UTC")):
        assert (
            op.put(f"/v1/zones/{zid}", json={"family": "a", "time_zone": tz, "spec": spec}).status_code == 201
        )
    again = _act(it, "sg2", T0, {**bare, **out["derived"]})
    assert again["derived"] == {} and again["setpoints"] == pytest.approx(out["setpoints"], abs=0)
    # a UTC zone at the same instant is at midnight; sent values win over the derivation
    utc = _act(it, "utc1", T0, bare)
    assert utc["derived"]["time_of_day_sin"] == pytest.approx(0.0, abs=1e-12)
    assert utc["derived"]["time_of_day_cos"] == pytest.approx(1.0)
    sent = _act(it, "sg3", T0, {**bare, "time_of_day_sin": 0.0, "time_of_day_cos": 1.0})
    assert set(sent["derived"]) == {"workload_next"}
    assert sent["setpoints"] == pytest.approx(utc["setpoints"], abs=0)
    # an unknown time zone is refused and changes nothing
    r = op.put("/v1/zones/sg1", json={"family": "a", "time_zone": "Mars/Olympus"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "time_zone"
    assert "IANA" in r.json()["error"]["message"]
    assert op.get("/v1/zones/sg1").json()["time_zone"] == "Asia/Singapore"


def test_units_are_converted_and_fahrenheit_without_a_unit_is_named(svc):
    op, it = svc.client("operator"), svc.client("integrator")
    make_zone(op, "units1")
    base = _act(it, "units1", T0, obs_a())
    # the same readings in F and W (and a spelling of C) give the same setpoints
    obs_us = obs_a(zone_air_temperature=24.0 * 9 / 5 + 32, it_power=90_000.0, supply_air_temperature=18.0)
    units = {"zone_air_temperature": "°F", "it_power": "W", "supply_air_temperature": "degC"}
    make_zone(op, "units2")  # a twin zone's first step, as base is units1's
    conv = _act(it, "units2", T0, obs_us, units=units)
    assert conv["setpoints"] == pytest.approx(base["setpoints"], abs=1e-9)
    # Fahrenheit with no unit: the error says so, for the action and for a spec
    r = it.post("/v1/zones/units1/actions",
                json={"timestamp": T0 + 1800, "observation": obs_a(zone_air_temperature=75.2), "on_invalid": "reject"})  # fmt: skip
    err = r.json()["error"]
    assert r.status_code == 422 and err["field"] == "observation.zone_air_temperature"
    assert "Fahrenheit" in err["message"] and "24.0 C" in err["message"] and '"units"' in err["message"]
    r = op.post("/v1/zones/units1/specs", json={"psi": {"temperature_setpoint": 75.2}, "reason": "r"})
    err = r.json()["error"]
    assert r.status_code == 422 and err["code"] == "invalid_input" and "Fahrenheit" in err["message"]
    assert err["field"] == "psi.temperature_setpoint"
    r = op.post("/v1/zones/units1/specs",
                json={"psi": {"temperature_setpoint": 75.2}, "units": {"temperature_setpoint": "F"}, "reason": "r"})  # fmt: skip
    assert r.status_code == 201 and r.json()["psi"]["temperature_setpoint"] == pytest.approx(24.0)
    # a genuine extrapolation (30 C) is still the envelope refusal, without a Fahrenheit hint
    r = op.post("/v1/zones/units1/specs", json={"psi": {"temperature_setpoint": 30}, "reason": "r"})
    assert r.json()["error"]["code"] == "outside_envelope" and "Fahrenheit" not in r.text
    # telemetry takes units too: W is stored as kW
    r = it.post("/v1/zones/units1/telemetry", json={
        "samples": [{"timestamp": T0, "it_power": 90_000.0, "workload_utilisation": 0.5,
                     "extra": {"zone_air_temperature": 75.2}}],
        "units": {"it_power": "W", "zone_air_temperature": "degF"}})  # fmt: skip
    assert r.status_code == 200, r.text
    r = it.post("/v1/zones/units1/telemetry", json={
        "samples": [{"timestamp": T0, "it_power": 90_000.0, "workload_utilisation": 0.5}]})  # fmt: skip
    assert r.status_code == 422 and r.json()["error"]["field"] == "samples.0.it_power"
    assert "looks like watts (90000 W = 90.0 kW)" in r.json()["error"]["message"]
    # a unit that is neither the family's nor convertible
    r = it.post("/v1/zones/units1/actions",
                json={"timestamp": T0 + 2700, "observation": obs_a(), "units": {"it_power": "A"}})  # fmt: skip
    assert r.status_code == 422 and r.json()["error"]["field"] == "units.it_power"
    assert "kW" in r.json()["error"]["message"]


def test_key_without_bearer_and_the_403_sentence(svc):
    bare = {"Authorization": KEYS["integrator"]}
    for method, path, kw in (("GET", "/v1/zones", {}), ("POST", "/v1/zones/x/actions", {"json": {}})):
        r = svc.client(None).request(method, path, headers=bare, **kw)
        msg = r.json()["error"]["message"]
        assert r.status_code == 401 and "Authorization: Bearer <key>" in msg and "no 'Bearer'" in msg, msg
    make_zone(svc.client("operator"), "auth1")
    r = svc.client("viewer").post("/v1/zones/auth1/actions", json={"timestamp": T0, "observation": obs_a()})
    msg = r.json()["error"]["message"]
    assert r.status_code == 403
    assert msg == ("This API key has the role 'viewer', which may not post telemetry or ask for actions; a key "
                   "with the roles admin and integrator may.")  # fmt: skip


def test_upper_case_bms_zone_ids_are_the_same_zone(svc):
    op, it = svc.client("operator"), svc.client("integrator")
    r = op.put("/v1/zones/DC1-ZONE1.AHU", json={"family": "a", "spec": {"mu": {"server_units": 120},
               "psi": {"temperature_setpoint": 24}, "reason": "commissioning"}})  # fmt: skip
    assert r.status_code == 201 and r.json()["id"] == "dc1-zone1.ahu"
    assert _act(it, "Dc1-Zone1.Ahu", T0, obs_a())["zone_id"] == "dc1-zone1.ahu"
    assert op.put("/v1/zones/dc1-zone1.ahu", json={"family": "a"}).status_code == 200  # not a second zone
    assert [z["id"] for z in op.get("/v1/zones").json()["zones"]].count("dc1-zone1.ahu") == 1
    r = op.put("/v1/zones/zone%201", json={"family": "a"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "zone_id"


def test_archive_purges_telemetry_and_is_recorded(svc):
    op, it = svc.client("operator"), svc.client("integrator")
    make_zone(op, "old1")
    for i in range(3):
        _act(it, "old1", T0 + 900 * i, obs_a())
    r = it.post("/v1/zones/old1/telemetry",
                json={"samples": [{"timestamp": T0, "it_power": 90.0, "workload_utilisation": 0.5}]})  # fmt: skip
    assert r.status_code == 200, r.text
    _wait_steps(op, "old1", 3)
    assert op.delete("/v1/zones/old1").status_code == 422  # reason is required
    assert it.delete("/v1/zones/old1", params={"reason": "decommissioned"}).status_code == 403
    r = op.delete("/v1/zones/old1", params={"reason": "hall 1 decommissioned"})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["purged"] == {"telemetry_aggregates": 1, "step_records": 3} and out["revisions_kept"] == 1
    assert out["archived_by"] == "env:operator"
    # it serves nothing more and says why; its registry stays; the id is not reused
    r = op.get("/v1/zones/old1")
    assert r.status_code == 404 and "archived" in r.json()["error"]["message"]
    r = it.post("/v1/zones/old1/actions", json={"timestamp": T0 + 3600, "observation": obs_a()})
    assert r.status_code == 404
    assert "old1" not in [z["id"] for z in op.get("/v1/zones").json()["zones"]]
    assert len(op.get("/v1/zones/old1/specs").json()["specs"]) == 1
    r = op.put("/v1/zones/old1", json={"family": "a"})
    assert r.status_code == 409 and "archived" in r.json()["error"]["message"]
    engine = create_engine(svc.env["DCOPILOT_DATABASE_URL"])
    with engine.connect() as conn:
        rows = conn.execute(
            text("SELECT kind, actor, reason, detail FROM zone_events WHERE zone_id='old1'")
        ).all()
        left = conn.execute(text("SELECT count(*) FROM action_steps WHERE zone_id='old1'")).scalar()
    engine.dispose()
    assert [(k, a, why) for k, a, why, _ in rows] == [("archived", "env:operator", "hall 1 decommissioned")]
    assert '"step_records": 3' in rows[0][3] and left == 0


def test_kpi_equals_the_sums_over_the_history(svc):
    op, it = svc.client("operator"), svc.client("integrator")
    make_zone(op, "kpi1")  # band 23..25 C
    temps = [24.0, 25.6, 26.2, 24.5, 22.1, 24.0, 25.2, 24.9, 23.0, 27.0, 24.0, 24.2]
    for i, t in enumerate(temps):
        meters = {"hvac_power": 10.0 + i, "water": 40.0 + 2 * i} if i % 4 != 3 else {"water": 1.0}
        _act(it, "kpi1", T0 + 900 * i, obs_a(zone_air_temperature=t, it_power=80.0 + i),
             meters=meters, on_invalid="fallback")  # fmt: skip
    _wait_steps(op, "kpi1", len(temps))
    # half-open [from, to): the step at `to` (step 10) belongs to the next window
    window = {"from": datetime.fromtimestamp(T0 + 900 * 2, UTC).isoformat(), "to": str(T0 + 900 * 10)}
    steps, after = [], None
    while True:  # page through the history with a small page
        page = op.get("/v1/zones/kpi1/history", params={**window, "limit": 3, **({"after": after} if after else {})}).json()  # fmt: skip
        steps += page["steps"]
        after = page["next_after"]
        if after is None:
            break
    assert [s["t"] for s in steps] == [T0 + 900 * i for i in range(2, 10)]
    k = op.get("/v1/zones/kpi1/kpi", params=window).json()
    h = 0.25
    assert k["steps"] == 8 and k["step_s"] == 900.0
    assert k["temperature_violation_ch"] == pytest.approx(sum(s["temperature_violation"] for s in steps) * h)
    assert k["temperature_violation_ch"] == pytest.approx((1.2 + 0.9 + 0.2 + 2.0) * h)  # 26.2 22.1 25.2 27
    assert k["out_of_band_share"] == pytest.approx(sum(s["temperature_violation"] > 0 for s in steps) / 8)
    assert k["fallback_share"] == pytest.approx(sum(s["mode"] == "fallback" for s in steps) / 8)
    hv = [s for s in steps if "hvac_power" in (s["meters"] or {})]
    hvac = sum(s["meters"]["hvac_power"] for s in hv) * h
    it_hv = sum(s["observation"]["it_power"] for s in hv) * h
    assert k["hvac_energy_kwh"] == pytest.approx(hvac) and k["hvac_metered_steps"] == len(hv) == 6
    assert k["pue"] == pytest.approx((it_hv + hvac) / it_hv)
    water = sum(s["meters"]["water"] for s in steps)
    assert k["water_l"] == pytest.approx(water)
    assert k["wue_l_per_kwh"] == pytest.approx(water / (sum(s["observation"]["it_power"] for s in steps) * h))
    assert k["it_energy_kwh"] == pytest.approx(sum(80.0 + i for i in range(2, 10)) * h)
    # the whole history as CSV: the same records and numbers
    r = op.get("/v1/zones/kpi1/history", params={**window, "format": "csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert [float(row["t"]) for row in rows] == [s["t"] for s in steps]
    assert [float(row["obs_zone_air_temperature"]) for row in rows] == temps[2:10]
    assert [float(row["sp_airflow_fraction"]) for row in rows] == [
        s["setpoints"]["airflow_fraction"] for s in steps
    ]
    assert rows[1]["meter_hvac_power"] == "" and rows[1]["meter_water"] == "1.0"  # step 3: water only
    assert rows[2]["meter_hvac_power"] == "14.0" and rows[2]["meter_water"] == "48.0" and rows[2]["mode"]
    # a bad window is refused
    r = op.get("/v1/zones/kpi1/kpi", params={"from": str(T0 + 900), "to": str(T0)})
    assert r.status_code == 422 and r.json()["error"]["field"] == "to"


def test_kpi_days_midnight_to_midnight_tile_the_whole(svc):
    """Two days and the next midnight's step: each day counts its 96 steps, the days sum to the whole."""
    op = svc.client("operator")
    make_zone(op, "kpi2")
    n = 2 * 96 + 1
    temps = [24.0 + 1.5 * math.sin(i / 7) for i in range(n)]  # in and out of the 23..25 C band
    steps = [{"zone_id": "kpi2", "timestamp": T0 + 900 * i, "observation": obs_a(zone_air_temperature=t),
              "meters": {"hvac_power": 10.0 + i % 5}} for i, t in enumerate(temps)]  # fmt: skip
    r = svc.client("integrator").post("/v1/actions/batch", json={"steps": steps})
    assert r.status_code == 200 and r.json()["served"] == n, r.text
    _wait_steps(op, "kpi2", n)
    day = 86400.0
    whole = op.get("/v1/zones/kpi2/kpi", params={"from": str(T0), "to": str(T0 + 3 * day)}).json()
    days = [op.get("/v1/zones/kpi2/kpi", params={"from": str(T0 + k * day), "to": str(T0 + (k + 1) * day)}).json()
            for k in range(3)]  # fmt: skip
    assert [d["steps"] for d in days] == [96, 96, 1] and whole["steps"] == n
    for key in ("temperature_violation_ch", "hvac_energy_kwh", "it_energy_kwh"):
        assert sum(d[key] for d in days) == pytest.approx(whole[key], rel=1e-12), key
    assert whole["temperature_violation_ch"] > 0
    assert days[0]["last_step"] == datetime.fromtimestamp(T0 + day - 900, UTC).isoformat().replace(
        "+00:00", "Z"
    )
    # the history reads the same window the same way
    page = op.get(
        "/v1/zones/kpi2/history", params={"from": str(T0), "to": str(T0 + day), "limit": 5000}
    ).json()
    assert len(page["steps"]) == 96


def test_point_list_for_bms_mapping(svc):
    c = svc.client("viewer")
    j = c.get("/v1/families/a/points").json()
    pts = {p["name"]: p for p in j["points"]}
    fam = c.get("/v1/families/a").json()
    assert [p["name"] for p in j["points"] if p["section"] == "observation"] == [
        o["name"] for o in fam["observations"]
    ]
    t = pts["zone_air_temperature"]
    assert (t["direction"], t["unit"], t["bacnet_object_type"], t["bacnet_units"], t["required"]) == (
        "read", "C", "analog-input", "degrees-celsius", True)  # fmt: skip
    assert (t["min"], t["max"]) == (10.0, 45.0) and t["description"]
    assert pts["time_of_day_sin"]["required"] is False and "derived" in pts["time_of_day_sin"]["description"]
    sp = pts["supply_air_temperature_setpoint"]
    assert (sp["direction"], sp["bacnet_object_type"], sp["conservative"]) == ("write", "analog-value", 18.0)
    assert pts["airflow_fraction"]["bacnet_object_type"] == "analog-output"
    assert pts["meters.hvac_power"]["unit"] == "kW" and not pts["meters.hvac_power"]["required"]
    r = c.get("/v1/families/a/points", params={"format": "csv"})
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert [row["name"] for row in rows] == [p["name"] for p in j["points"]]
    assert rows[0]["bacnet_object_type"] == "analog-input" and float(rows[0]["max"]) == 45.0
    assert c.get("/v1/families/zz/points").status_code == 404
    # the descriptions that were only in the weights' metadata
    assert all(o["description"] for o in fam["observations"] + fam["actions"] + fam["psi"] + fam["mu"])
