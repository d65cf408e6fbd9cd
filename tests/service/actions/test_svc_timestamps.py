"""Timestamps over HTTP: the documented range, milliseconds refused with a hint, ISO 8601 accepted,
reads that survive whatever an older version stored, and a zone clock that one bad step cannot pin."""

from __future__ import annotations

import time
from datetime import UTC, datetime

import pytest
from sqlalchemy import create_engine, insert, update
from svc_testlib import make_zone, obs_a

from service.db.models import ActionStep, Zone
from service.timestamps import EARLIEST, LATEST, parse_timestamp


def act(client, zone: str, ts: object) -> tuple[int, dict]:
    r = client.post(
        f"/v1/zones/{zone}/actions",
        json={"timestamp": ts, "observation": obs_a(), "on_invalid": "fallback"},
    )
    return r.status_code, r.json()


@pytest.mark.parametrize(
    ("ts", "hint"),
    [
        (1e12, "looks like milliseconds"),
        (1.7e15, "looks like microseconds"),
        (1e11, "outside 2000-01-01 .. 2100-01-01"),
        (-1.0, "outside"),
        (True, "not a boolean"),
        ("2026-12-16T02:00:00", "no UTC offset"),
        ("yesterday", "not an ISO 8601 time"),
        ("1700000000", "not an ISO 8601 time"),
        ("2150-01-01T00:00:00Z", "outside"),
    ],
)
def test_bad_timestamps_are_422_with_a_hint(shared_service, ts, hint) -> None:
    c = shared_service.client("admin")
    make_zone(c, "ts-bad")
    status, body = act(c, "ts-bad", ts)
    assert status == 422 and body["error"]["field"] == "timestamp", body
    assert hint in body["error"]["message"]
    r = c.post(
        "/v1/zones/ts-bad/telemetry",
        json={"samples": [{"timestamp": ts, "it_power": 96.0, "workload_utilisation": 0.5}]},
    )
    assert r.status_code == 422 and r.json()["error"]["field"] == "samples.0.timestamp", r.text
    assert hint in r.json()["error"]["message"]


def test_iso_8601_is_accepted_everywhere(shared_service) -> None:
    c = shared_service.client("admin")
    make_zone(c, "ts-iso")
    now = datetime.now(UTC).replace(microsecond=0)
    status, body = act(c, "ts-iso", now.isoformat().replace("+00:00", "Z"))
    assert status == 200 and body["timestamp"] == now.timestamp()
    assert "stale" not in body["safety"]["fallback_reasons"]  # it is the wall-clock time, not garbage
    plus_one = now.astimezone().isoformat()  # the same instant with the host's offset
    r = c.post(
        "/v1/zones/ts-iso/telemetry",
        json={"samples": [{"timestamp": plus_one, "it_power": 96.0, "workload_utilisation": 0.5}]},
    )
    assert r.status_code == 200 and r.json()["accepted"] == 1, r.text


def test_parse_timestamp_bounds() -> None:
    assert parse_timestamp(EARLIEST) == EARLIEST and parse_timestamp(LATEST) == LATEST
    assert parse_timestamp("2000-01-01T00:00:00Z") == EARLIEST
    assert parse_timestamp("2026-12-16T03:00:00+01:00") == parse_timestamp("2026-12-16T02:00:00Z")


def test_reads_survive_stored_garbage_times(start_service, sqlite_url, models_dir) -> None:
    """Rows written before the range check (a millisecond step time, a millisecond estimate time) do
    not break GET /v1/zones, and real telemetry still moves the estimate."""
    svc = start_service(sqlite_url, models_dir)
    c = svc.client("admin")
    make_zone(c, "ts-old")
    engine = create_engine(sqlite_url)
    with engine.begin() as conn:
        conn.execute(
            insert(ActionStep.__table__),
            [
                {
                    "zone_id": "ts-old",
                    "t": 1e12,
                    "received_at": 1e12,
                    "mode": "fallback",
                    "reasons": "",
                    "observation": {},
                    "action": {},
                    "compute_us": 1.0,
                }
            ],
        )
        conn.execute(
            update(Zone).where(Zone.id == "ts-old").values(mu_estimate_time=1e12, mu_pending_since=1e13)
        )
    engine.dispose()
    for path in ("/v1/zones", "/v1/zones/ts-old"):
        r = c.get(path)
        assert r.status_code == 200, r.text
    zone = c.get("/v1/zones/ts-old").json()
    assert zone["sla"]["last_step_at"] is None and zone["mu_estimate_at"] is None
    t0 = time.time() - 3600
    us = [0.3 + 0.4 * (i % 7) / 6 for i in range(60)]
    samples = [
        {"timestamp": t0 + 60 * i, "it_power": 100 * (0.5 + 0.5 * u), "workload_utilisation": u}
        for i, u in enumerate(us)
    ]
    r = c.post("/v1/zones/ts-old/telemetry", json={"samples": samples})
    assert r.status_code == 200, r.text
    assert r.json()["mu_estimate"] == pytest.approx(100.0)  # not skipped as "late" behind 1e12
    assert c.get("/v1/zones/ts-old").json()["mu_estimate_at"] is not None


def test_zone_clock_is_not_pinned_by_one_far_future_step(start_service, sqlite_url, models_dir) -> None:
    svc = start_service(sqlite_url, models_dir, DCOPILOT_STALENESS_CLOCK="zone")
    c = svc.client("admin")
    make_zone(c, "ts-pin")
    t = time.time()
    assert act(c, "ts-pin", t)[0] == 200
    _, bad = act(c, "ts-pin", 4.0e9)  # year 2096: in range, but a slip
    assert "stale" not in bad["safety"]["fallback_reasons"]
    reasons = [act(c, "ts-pin", t + 900.0 * k)[1]["safety"]["fallback_reasons"] for k in range(1, 6)]
    assert ["stale" in r for r in reasons] == [True, True, False, False, False]
    _, old = act(c, "ts-pin", t - 7200.0)  # a single replayed old step is still stale
    assert "stale" in old["safety"]["fallback_reasons"]


def test_zone_clock_stays_stale_for_a_gateway_replaying_old_readings(
    start_service, sqlite_url, models_dir
) -> None:
    """No jump ahead, so nothing to re-anchor: readings two hours old stay stale however many arrive."""
    svc = start_service(sqlite_url, models_dir, DCOPILOT_STALENESS_CLOCK="zone")
    c = svc.client("admin")
    make_zone(c, "ts-replay")
    t = time.time() - 86400.0
    for k in range(8):
        assert "stale" not in act(c, "ts-replay", t + 900.0 * k)[1]["safety"]["fallback_reasons"]
    newest = t + 900.0 * 7
    reasons = [
        act(c, "ts-replay", newest - 7200.0 + 900.0 * k)[1]["safety"]["fallback_reasons"] for k in range(1, 6)
    ]
    assert all("stale" in r for r in reasons)
    assert "stale" not in act(c, "ts-replay", newest + 900.0)[1]["safety"]["fallback_reasons"]
