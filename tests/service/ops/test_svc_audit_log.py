"""The audit log and the log format, from real service processes: one structured line (who, what, why,
where) per operator-visible change, JSON lines by a setting, the same timestamped format for access
lines, and a bad setting refused in one line with no traceback."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from datetime import UTC, datetime

import pytest
from conftest import ROOT
from sqlalchemy import create_engine, update
from svc_testlib import make_zone

from service.db.models import Zone, utcnow


def _samples(n: float, start: float, count: int) -> list[dict]:
    out = []
    for i in range(count):
        u = 0.3 + 0.4 * (i % 7) / 6
        out.append({"timestamp": start + 60 * i, "it_power": n * (0.5 + 0.5 * u), "workload_utilisation": u})
    return out


def _lines(svc) -> list[dict]:
    return [json.loads(line) for line in svc.log.read_text().splitlines() if line.startswith("{")]


def _audit(svc) -> list[dict]:
    return [r for r in _lines(svc) if r["logger"] == "dcopilot.audit"]


def test_every_change_writes_one_json_audit_line(start_service, sqlite_url, models_dir):
    svc = start_service(
        sqlite_url, models_dir, "info", DCOPILOT_LOG_FORMAT="json", DCOPILOT_ACCESS_LOG="true",
        DCOPILOT_STALENESS_CLOCK="zone",
    )  # fmt: skip
    op, ic = svc.client("operator"), svc.client("integrator")
    make_zone(op, "au1")  # zone.created + spec.posted r1
    r = op.post("/v1/zones/au1/specs", json={"psi": {"temperature_setpoint": 25.0}, "reason": "summer"})
    assert r.status_code == 201
    assert op.post("/v1/zones/au1/specs/1/rollback", json={"reason": "too warm"}).status_code == 201
    assert op.post("/v1/zones/au1/specs/1/rollback", json={"reason": "again"}).status_code == 409
    # a telemetry-driven regeneration (sustained 120 -> 140 servers, as in the contract test)
    t0 = 1.7e9
    for n, start, count in ((121.0, t0, 60), (140.0, t0 + 3600, 20), (140.0, t0 + 4800, 90)):
        ic.post("/v1/zones/au1/telemetry", json={"samples": _samples(n, start, count)})
    r = ic.post("/v1/zones/au1/telemetry", json={"samples": _samples(140.0, t0 + 10200, 35)})
    assert r.json()["regenerated"], r.text
    # the safety layer's distrust (set here in the database), then an operator trusts the policy again
    engine = create_engine(sqlite_url)
    with engine.begin() as conn:
        conn.execute(
            update(Zone)
            .where(Zone.id == "au1")
            .values(policy_distrusted_at=utcnow(), policy_distrust_share=0.4)
        )
    engine.dispose()
    r = op.post("/v1/zones/au1/policy-trust", json={"reason": "door left open, fixed"})
    assert r.status_code == 200, r.text
    r = op.delete("/v1/zones/au1", params={"reason": "hall decommissioned"})
    assert r.status_code == 200, r.text
    env = {**svc.env, "PYTHONPATH": str(ROOT)}
    run = lambda *a: subprocess.run([sys.executable, "-m", "service", *a], cwd=ROOT, env=env,  # noqa: E731
                                    capture_output=True, text=True, timeout=60)  # fmt: skip
    created = run("create-key", "--role", "viewer", "--name", "dash")
    assert created.returncode == 0, created.stderr
    prefix = created.stdout.strip()[:12]
    assert run("revoke-key", prefix).returncode == 0

    lines = _audit(svc)
    events = [(a["event"], a.get("revision")) for a in lines]
    assert events == [
        ("zone.created", None),
        ("spec.posted", 1),
        ("spec.posted", 2),
        ("spec.rollback", 3),
        ("spec.regenerated", 4),
        ("trust.re_enabled", None),
        ("zone.archived", None),
    ], events
    by = {a["event"]: a for a in lines}
    assert by["spec.posted"]["actor"] == "env:operator" and by["spec.posted"]["reason"] == "summer"
    assert by["spec.posted"]["zone"] == "au1" and by["spec.posted"]["psi"] == {"temperature_setpoint": 25.0}
    rb = by["spec.rollback"]
    assert (rb["rollback_of"], rb["reason"], rb["mu"]) == (1, "too warm", {"server_units": 120.0})
    regen = by["spec.regenerated"]
    assert regen["reason"].startswith("telemetry: server_units estimate") and regen["zone"] == "au1"
    assert abs(regen["mu"]["server_units"] - 140.0) < 3
    assert by["trust.re_enabled"]["reason"] == "door left open, fixed"
    archived = by["zone.archived"]
    assert archived["reason"] == "hall decommissioned" and archived["actor"] == "env:operator"
    assert set(archived["purged"]) == {"telemetry_aggregates", "step_records"}
    for a in lines:  # each line: when, who, what, why
        assert datetime.strptime(a["time"], "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=UTC) <= datetime.now(UTC)
        assert a["level"] == "INFO" and a["actor"] and "reason" in a and a["message"].startswith("audit ")
    # the admin commands' lines, from their own processes (stderr), in the same format
    key_lines = [json.loads(x) for x in (created.stderr + run("revoke-key", "nosuch").stderr).splitlines()
                 if x.startswith("{")]  # fmt: skip
    assert [k["event"] for k in key_lines] == ["key.created"]
    assert key_lines[0]["name"] == "dash" and key_lines[0]["role"] == "viewer"
    assert key_lines[0]["actor"].startswith("cli")
    # access lines: the same JSON lines, with a timestamp and the request's fields
    access = [r for r in _lines(svc) if r["logger"] == "uvicorn.access"]
    assert any(a["method"] == "DELETE" and a["path"].startswith("/v1/zones/au1") and a["status"] == 200
               for a in access)  # fmt: skip
    assert all(re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", a["time"]) for a in access)


def test_text_format_is_one_format_for_app_and_access_lines(start_service, sqlite_url, models_dir):
    svc = start_service(sqlite_url, models_dir, "info", DCOPILOT_ACCESS_LOG="true")
    make_zone(svc.client("operator"), "au2")
    svc.client("viewer").get("/v1/zones")
    svc.stop()
    text = svc.log.read_text().splitlines()
    stamp = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z (INFO|WARNING|ERROR) "
    audit = [x for x in text if " dcopilot.audit: " in x]
    assert len(audit) == 2 and all(re.match(stamp + "dcopilot.audit: audit ", x) for x in audit), audit
    assert re.match(stamp + r"dcopilot.audit: audit spec.posted actor=env:operator reason=test zone=au2 "
                    r"revision=1 ", audit[1])  # fmt: skip
    access = [x for x in text if " uvicorn.access: " in x]
    assert access and all(re.match(stamp + r"uvicorn.access: 127.0.0.1:\d+ - \"", x) for x in access)
    assert any('"GET /v1/zones HTTP/1.1" 200' in x for x in access)


@pytest.mark.parametrize(
    ("env", "setting"),
    [
        ({"DCOPILOT_API_KEYS": "operator:nokey"}, "DCOPILOT_API_KEYS"),
        ({"DCOPILOT_PORT": "eighty"}, "DCOPILOT_PORT"),
        ({"DCOPILOT_LOG_FORMAT": "xml"}, "DCOPILOT_LOG_FORMAT"),
        ({"DCOPILOT_HANDOFF_ENTER_NOW_MARGIN_C": "0.1"}, "DCOPILOT_HANDOFF_ENTER_NOW_MARGIN_C"),
    ],
)
def test_a_bad_setting_is_one_line_and_a_nonzero_exit(env, setting, tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "service", "serve"],
        cwd=ROOT,
        env={
            **os.environ,
            "PYTHONPATH": str(ROOT),
            "DCOPILOT_DATABASE_URL": f"sqlite:///{tmp_path}/x.db",
            **env,
        },
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"dcopilot-service: invalid setting: {setting}"), lines[0]


def test_the_safety_layers_distrust_is_one_warning_audit_line(tmp_path, caplog):
    from service.actions.recorder import StepRecorder
    from service.actions.safety.trust import TrustChange, TrustEvent
    from service.db.engine import make_engine
    from service.db.migrate import upgrade
    from service.metrics import ServiceMetrics

    engine = make_engine(f"sqlite:///{tmp_path / 'r.db'}")
    upgrade(engine)
    with engine.begin() as conn:
        conn.execute(Zone.__table__.insert().values(id="z1", family="a", created_by="t", version=3))
    recorder = StepRecorder(engine, ServiceMetrics(10), 0.2, 100)
    with caplog.at_level("INFO", logger="dcopilot.audit"):
        change = TrustChange(TrustEvent.DISTRUSTED, 1.7e9, 0.4, 1.7e9 + 21600, 0)
        recorder.trust("z1", 3, change, "why")
        recorder.trust("z1", 3, change, "why")  # the zone moved on (version 4): no second line
        recorder.flush()
        probation = TrustChange(TrustEvent.PROBATION, 1.7e9 + 21600, 0.0, 1.7e9 + 21600, 0)
        recorder.trust("z1", 4, probation, "retried")
        recorder.flush()
    with engine.connect() as conn:
        row = conn.execute(
            Zone.__table__.select().with_only_columns(
                Zone.version, Zone.policy_distrusted_at, Zone.policy_probation_at, Zone.policy_probation_count
            )
        ).one()
    engine.dispose()
    assert row[0] == 5 and row[1] is None and row[2].timestamp() == 1.7e9 + 21600 and row[3] == 0
    lines = [r for r in caplog.records if r.name == "dcopilot.audit"]
    assert [(r.audit["event"], r.levelname) for r in lines[1:]] == [("trust.probation", "INFO")]
    lines = lines[:1]
    assert len(lines) == 1 and lines[0].levelname == "WARNING"
    assert lines[0].audit == {
        "event": "trust.distrusted",
        "actor": "safety-layer",
        "reason": "why",
        "zone": "z1",
    }
