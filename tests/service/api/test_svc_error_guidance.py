"""Errors that guide the integrator, over HTTP: every bad field in one round trip, the fallback named where
a reading is refused, percent and Fahrenheit hints, the point list's BACnet unit names accepted, dry-bulb
>= wet-bulb, and a /readyz that says why it is not ready."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a

F = {"zone_air_temperature": 75.2, "supply_air_temperature": 64.4, "outdoor_dry_bulb": 77.0}


@pytest.fixture(scope="module")
def c(shared_service):
    admin = shared_service.client("admin")
    make_zone(admin, "eg")
    return shared_service.client("integrator")


def act(c, **body):
    return c.post("/v1/zones/eg/actions", json={"timestamp": time.time(), **body})


def test_every_reading_in_fahrenheit_is_listed_in_one_answer(c):
    r = act(c, observation=obs_a(**F, outdoor_wet_bulb=68.0))
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    fields = [e["field"] for e in err["errors"]]
    assert fields == [f"observation.{n}" for n in (*F, "outdoor_wet_bulb")]
    assert err["field"] == "observation.zone_air_temperature" and err["code"] == "invalid_input"
    assert err["message"].startswith("4 invalid fields: observation.zone_air_temperature=75.2 is outside")
    assert all(e["code"] == "out_of_range" and "looks like Fahrenheit" in e["message"] for e in err["errors"])
    for name in (*F, "outdoor_wet_bulb"):
        assert f"observation.{name}=" in err["message"]
    assert "(+" not in err["message"]


def test_a_null_reading_points_at_the_fallback(c):
    err = act(c, observation=obs_a(zone_air_temperature=None)).json()["error"]
    assert err["field"] == "observation.zone_air_temperature" and "is missing" in err["message"]
    assert '"on_invalid": "fallback"' in err["message"] and "DCOPILOT_ACTIONS_ON_INVALID" in err["message"]
    r = act(c, observation=obs_a(zone_air_temperature=None), on_invalid="fallback")
    assert r.status_code == 200 and r.json()["mode"] == "fallback"


def test_a_fraction_sent_as_a_percentage_gets_the_hint(c):
    err = act(c, observation=obs_a(workload_utilisation=62.0)).json()["error"]
    assert err["field"] == "observation.workload_utilisation"
    assert "62 looks like a percentage; send 0.62" in err["message"]
    r = act(c, observation=obs_a(workload_utilisation=62.0), units={"workload_utilisation": "percent"})
    assert r.status_code == 200, r.text


def test_the_point_lists_bacnet_units_are_accepted(c, shared_service):
    points = shared_service.client("viewer").get("/v1/families/a/points").json()["points"]
    units = {p["name"]: p["bacnet_units"] for p in points if p["section"] == "observation"}
    assert {"degrees-celsius", "kilowatts", "no-units"} <= set(units.values())
    obs = obs_a()
    r = act(c, observation=obs, units={k: v for k, v in units.items() if k in obs})
    assert r.status_code == 200, r.text
    # Fahrenheit by its BACnet name is converted
    r = act(
        c, observation=obs_a(zone_air_temperature=75.2), units={"zone_air_temperature": "degrees-fahrenheit"}
    )
    assert r.status_code == 200, r.text
    # no-units is the family's own unit only where the point list suggests it: not for a temperature
    err = act(c, observation=obs, units={"zone_air_temperature": "no-units"}).json()["error"]
    assert err["field"] == "units.zone_air_temperature" and "degrees-celsius" in err["message"]
    # family c's humidity points: percent-relative-humidity
    op = shared_service.client("operator")
    make_zone(op, "egc", family="c")
    points = shared_service.client("viewer").get("/v1/families/c/points").json()["points"]
    obs_c = obs_a(zone_relative_humidity=50.0, outdoor_relative_humidity=60.0)
    units = {
        p["name"]: p["bacnet_units"] for p in points if p["section"] == "observation" and p["name"] in obs_c
    }
    assert units["zone_relative_humidity"] == "percent-relative-humidity"
    r = c.post("/v1/zones/egc/actions", json={"timestamp": time.time(), "observation": obs_c, "units": units})
    assert r.status_code == 200, r.text
    r = op.post(
        "/v1/zones/eg/specs/preview",
        json={"mu": {"server_units": 130}, "psi": {"temperature_setpoint": 75.2},
              "units": {"server_units": "no-units", "temperature_setpoint": "degrees-fahrenheit"}},
    )  # fmt: skip
    assert r.status_code == 200, r.text
    assert r.json()["psi"]["temperature_setpoint"] == pytest.approx(24.0)


def test_a_wet_bulb_above_the_dry_bulb_names_both(c):
    # a wet-bulb sent in F (34 F = 1.1 C) is plausible read as C, but not beside a 2 C dry-bulb
    r = act(c, observation=obs_a(outdoor_dry_bulb=2.0, outdoor_wet_bulb=34.0))
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["field"] == "observation.outdoor_wet_bulb"
    assert "observation.outdoor_wet_bulb=34 is above observation.outdoor_dry_bulb=2" in err["message"]
    assert "34 looks like Fahrenheit (34 F = 1.1 C)" in err["message"]
    # within the sensor tolerance, and the fallback on request
    assert act(c, observation=obs_a(outdoor_dry_bulb=20.0, outdoor_wet_bulb=20.4)).status_code == 200
    r = act(c, observation=obs_a(outdoor_dry_bulb=2.0, outdoor_wet_bulb=34.0), on_invalid="fallback")
    assert r.status_code == 200 and "out_of_range" in r.json()["safety"]["fallback_reasons"]


def test_schema_errors_list_every_field(shared_service):
    op = shared_service.client("operator")
    r = op.post(
        "/v1/zones/eg/specs",
        json={"mu": {"server_units": "120"}, "psi": {"temperature_setpoint": True}, "colour": 1},
    )
    assert r.status_code == 422
    err = r.json()["error"]
    assert err["code"] == "invalid_request" and err["field"] == "mu.server_units"
    assert {e["field"] for e in err["errors"]} == {
        "mu.server_units",
        "psi.temperature_setpoint",
        "reason",
        "colour",
    }
    assert err["message"].startswith("4 invalid fields: ")
    assert "reason: Field required" in err["message"] and "colour: unknown field" in err["message"]


def test_readyz_without_artefacts_says_why(start_service, sqlite_url, tmp_path):
    empty = tmp_path / "no-models"
    empty.mkdir()
    svc = start_service(sqlite_url, empty)
    r = svc.client(None).get("/readyz")
    assert r.status_code == 503
    body = r.json()
    assert not body["ready"] and body["families"] == [] and len(body["reasons"]) == 1
    assert body["reasons"][0].startswith(f"no artefact is loaded: DCOPILOT_MODELS_DIR ({empty})")
