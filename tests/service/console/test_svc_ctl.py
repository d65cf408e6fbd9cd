"""The operator CLI (`python -m service ctl`, installed as `dcopilot`) against a live service: tables, the
preview before a post, rollback, exit codes and the service's error messages."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import KEYS, ROOT
from svc_testlib import make_zone


def ctl(svc, role: str | None, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DCOPILOT_")}
    env["DCOPILOT_URL"] = svc.url
    if role:
        env["DCOPILOT_API_KEY"] = KEYS[role]
    return subprocess.run(
        [sys.executable, "-m", "service", "ctl", *args], cwd=ROOT, env=env, capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def svc(shared_service):
    make_zone(shared_service.client("operator"), "cli1")
    return shared_service


def test_zones_list_and_show(svc):
    r = ctl(svc, "viewer", "zones", "list")
    assert r.returncode == 0, r.stderr
    header, rule, *rows = r.stdout.splitlines()
    assert header.split()[:4] == ["zone", "family", "sla", "controller"] and set(rule) <= {"-", " "}
    row = next(x for x in rows if x.startswith("cli1 "))
    assert (
        row.split()[:6] == ["cli1", "a", "unknown", "-", "trusted", "r1"] and "temperature_setpoint=24" in row
    )
    r = ctl(svc, "viewer", "zones", "show", "cli1")
    assert r.returncode == 0 and "active psi               temperature_setpoint=24" in r.stdout
    assert r.stderr == ""  # quiet: nothing but the answer
    r = ctl(svc, "viewer", "zones", "show", "nosuch")
    assert r.returncode == 1 and r.stderr.startswith("dcopilot: 404 not_found: zone 'nosuch' does not exist")


def test_post_previews_then_activates_and_rollback(svc):
    r = ctl(
        svc,
        "operator",
        "specs",
        "post",
        "cli1",
        "--psi",
        "temperature_setpoint=25.5",
        "--reason",
        "cli: warmer",
    )
    assert r.returncode == 0, r.stderr
    assert "against r1: inside the trained envelope" in r.stdout
    assert (
        "psi.temperature_setpoint  C     24      25.5" in r.stdout
        and "posted: zone cli1 r2 is active" in r.stdout
    )
    # a refused preview posts nothing: exit 1, the envelope in the message
    r = ctl(
        svc, "operator", "specs", "post", "cli1", "--psi", "temperature_setpoint=30", "--reason", "too warm"
    )
    assert r.returncode == 1 and "REFUSED" in r.stderr and "[22, 27]" in r.stderr
    r = ctl(
        svc,
        "operator",
        "specs",
        "post",
        "cli1",
        "--psi",
        "temperature_setpoint=23",
        "--reason",
        "x",
        "--dry-run",
    )
    assert r.returncode == 0 and "posted" not in r.stdout
    specs = svc.client("viewer").get("/v1/zones/cli1/specs").json()["specs"]
    assert [s["revision"] for s in specs] == [2, 1] and specs[0]["reason"] == "cli: warmer"
    assert specs[0]["actor"] == "env:operator" and specs[0]["psi"] == {"temperature_setpoint": 25.5}
    # --dry-run: what the rollback would activate against r2, nothing written
    r = ctl(svc, "operator", "specs", "rollback", "cli1", "1", "--reason", "cli: back", "--dry-run")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("rollback of zone cli1 to r1 (active: r2): would re-activate it")
    assert "psi.temperature_setpoint  C     25.5    24" in r.stdout and "rolled back" not in r.stdout
    assert len(svc.client("viewer").get("/v1/zones/cli1/specs").json()["specs"]) == 2
    r = ctl(svc, "operator", "specs", "rollback", "cli1", "1", "--reason", "cli: back")
    assert r.returncode == 0 and "rolled back to r1: zone cli1 r3 is active" in r.stdout, r.stderr
    assert r.stdout.startswith("rollback of zone cli1 to r1 (active: r2)")
    # a repeat is refused before anything is posted: r3 already has r1's spec
    r = ctl(svc, "operator", "specs", "rollback", "cli1", "1", "--reason", "cli: again")
    assert r.returncode == 1 and "REFUSED" in r.stderr and "already active" in r.stderr
    r = ctl(svc, "viewer", "--json", "specs", "list", "cli1")
    listed = json.loads(r.stdout)
    assert [(s["revision"], s["rollback_of"], s["active"]) for s in listed] == [
        (3, 1, True),
        (2, None, False),
        (1, None, False),
    ]
    r = ctl(svc, "viewer", "specs", "list", "cli1")
    assert "rollback of r1" in r.stdout and "cli: back" in r.stdout


def test_roles_usage_and_unreachable(svc):
    r = ctl(svc, "viewer", "specs", "post", "cli1", "--psi", "temperature_setpoint=24", "--reason", "x")
    assert r.returncode == 1 and "403 forbidden" in r.stderr and "viewer" in r.stderr
    r = ctl(svc, None, "zones", "list")
    assert r.returncode == 1 and "401 unauthorized" in r.stderr and "DCOPILOT_API_KEY" in r.stderr
    r = ctl(svc, "operator", "specs", "post", "cli1", "--psi", "temperature_setpoint=24")
    assert r.returncode == 2 and "--reason" in r.stderr
    r = ctl(svc, "operator", "specs", "post", "cli1", "--psi", "temperature_setpoint=warm", "--reason", "x")
    assert r.returncode == 2 and "NAME=NUMBER" in r.stderr
    r = ctl(svc, "operator", "keys", "list")
    assert r.returncode == 1 and "403 forbidden" in r.stderr
    r = ctl(svc, "admin", "keys", "list")
    assert r.returncode == 0 and all(f"env:{role}" in r.stdout for role in KEYS)
    assert not any(k in r.stdout for k in KEYS.values())
    r = ctl(svc, "viewer", "--url", "http://127.0.0.1:9", "zones", "list")
    assert r.returncode == 3 and "cannot reach the service at http://127.0.0.1:9" in r.stderr


def test_numbers_are_formatted_for_people():
    """The floats of issue 27 (an estimate's error of 7e-13, a slope of 1e-11 %/K, a generation time of
    721.1719999986599 us) read as numbers, never exponents or 16 digits."""
    from service.ctl.tables import duration, fmt, number, pairs, plus_minus

    assert plus_minus(145.00000000071, 7.08e-13) == "145 ± 0"
    assert plus_minus(1e-11, 4.1e-12, "%/K") == "0 ± 0 %/K"
    assert plus_minus(120.34, 2.345, "kW") == "120.3 ± 2.3 kW"
    assert number(721.1719999986599) == "721.2" and number(721.1719999986599 / 1000, 3) == "0.721"
    assert [fmt(v) for v in (24.0, 25.5, 0.123456, 0.0012345, -1e-5, 12345.678, 1e6)] == [
        "24", "25.5", "0.1235", "0.0012", "0", "12346", "1000000",
    ]  # fmt: skip
    assert pairs({"temperature_setpoint": 23.000000000004, "server_units": 120.0}) == (
        "temperature_setpoint=23, server_units=120"
    )
    assert [duration(x) for x in (40, 720, 5.2 * 3600, 13e6)] == ["40 s", "12 min", "5.2 h", "150 d"]
    # a silent zone's row says stale and for how long, not "ok"
    from service.ctl.commands import _zone_row

    z = {"id": "z", "family": "a", "sla": {"state": "stale", "last_step_age_s": 13e6, "mode": "policy"},
         "active_spec": None, "policy_trust": None}  # fmt: skip
    assert _zone_row(z)[2] == "stale 150 d"


def test_fahrenheit_entry_is_converted_and_both_are_shown(svc):
    make_zone(svc.client("operator"), "cli2")
    r = ctl(svc, "operator", "specs", "preview", "cli2", "--psi", "temperature_setpoint=77",
            "--units", "temperature_setpoint=F")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "psi.temperature_setpoint  C     24      25 (77 F entered)" in r.stdout
    r = ctl(svc, "operator", "specs", "post", "cli2", "--psi", "temperature_setpoint=74.3",
            "--units", "temperature_setpoint=°F", "--reason", "cli: tenant asked in F")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "23.5 (74.3 °F entered)" in r.stdout and "psi temperature_setpoint=23.5;" in r.stdout
    active = svc.client("viewer").get("/v1/zones/cli2").json()["active_spec"]
    assert active["psi"]["temperature_setpoint"] == pytest.approx(23.5, abs=1e-9)
    assert "generated in " in r.stdout and "e-" not in r.stdout.split("generated in ")[1]
    # a refused unit is the service's message; a malformed or unused --units is a usage error
    r = ctl(svc, "operator", "specs", "preview", "cli2", "--psi", "temperature_setpoint=297",
            "--units", "temperature_setpoint=kW")  # fmt: skip
    assert r.returncode == 1 and "unit 'kW' of 'temperature_setpoint' is not accepted" in r.stderr
    r = ctl(svc, "operator", "specs", "preview", "cli2", "--psi", "temperature_setpoint=75", "--units", "F")
    assert r.returncode == 2 and "NAME=UNIT" in r.stderr
    r = ctl(svc, "operator", "specs", "preview", "cli2", "--units", "temperature_setpoint=F")
    assert r.returncode == 2 and "no --psi or --mu gives" in r.stderr
