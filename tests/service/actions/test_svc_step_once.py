"""A step is served and recorded once: a retried (zone, timestamp) gets its first answer back (single and
batch, over HTTP), a different request for a served step is a 409 naming the field, the database keeps
one record per step (also when two replicas write it; migration 0010 removes old duplicates). Archiving:
actions and telemetry on an archived zone say when and by whom, and no step record of the zone lands
after its purge (buffered here, or written by another replica)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, text
from svc_testlib import make_zone, obs_a, postgres_url

T0 = 1_800_000_000.0


def _records(url: str, zone: str) -> list[tuple[float, str]]:
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            q = text("SELECT t, mode FROM action_steps WHERE zone_id = :z ORDER BY id")
            return [(float(t), m) for t, m in conn.execute(q, {"z": zone})]
    finally:
        engine.dispose()


def _wait_records(url: str, zone: str, n: int) -> list[tuple[float, str]]:
    deadline = time.monotonic() + 10
    while len(_records(url, zone)) < n and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # and nothing more arrives (the recorder flushes every 0.2 s)
    return _records(url, zone)


def test_a_retried_step_gets_its_first_answer_and_state_does_not_advance(shared_service) -> None:
    """25.3 C is 0.3 C past the 23-25 C band: two consecutive steps hand the zone to the fallback. The same
    step sent twice (a gateway's retry) is one step: the retry is the first answer, marked replayed, the
    hand-off has not advanced, and one record is stored; the next real step is the second one past."""
    c = shared_service.client("integrator")
    make_zone(shared_service.client("operator"), "once1")
    body = {"timestamp": time.time(), "observation": obs_a(zone_air_temperature=25.3)}
    first = c.post("/v1/zones/once1/actions", json=body)
    again = c.post("/v1/zones/once1/actions", json=body)
    assert first.status_code == again.status_code == 200, again.text
    a, b = first.json(), again.json()
    assert "replayed" not in a and b.pop("replayed") is True
    assert a == b  # setpoints, safety verdict, compute_us: the first answer byte for byte
    assert a["safety"]["handoff"]["state"] == "policy"
    nxt = c.post("/v1/zones/once1/actions", json={**body, "timestamp": body["timestamp"] + 60}).json()
    assert (
        nxt["safety"]["handoff"]["state"] == "fallback"
        and "sla_violation" in nxt["safety"]["fallback_reasons"]
    )
    got = _wait_records(shared_service.env["DCOPILOT_DATABASE_URL"], "once1", 2)
    assert [t for t, _ in got] == [body["timestamp"], body["timestamp"] + 60]


def test_the_same_step_with_another_observation_is_a_409_naming_the_field(shared_service) -> None:
    c = shared_service.client("integrator")
    make_zone(shared_service.client("operator"), "once2")
    t = time.time()
    assert c.post("/v1/zones/once2/actions", json={"timestamp": t, "observation": obs_a()}).status_code == 200
    r = c.post("/v1/zones/once2/actions", json={"timestamp": t, "observation": obs_a(it_power=97.0)})
    assert r.status_code == 409, r.text
    err = r.json()["error"]
    assert err["code"] == "conflict" and err["field"] == "observation.it_power"
    assert (
        "it_power=90.0" in err["message"] and "97.0" in err["message"] and "new timestamp" in err["message"]
    )
    # the same readings in other units are another request too (units are part of the step)
    r = c.post(
        "/v1/zones/once2/actions", json={"timestamp": t, "observation": obs_a(), "units": {"it_power": "kW"}}
    )
    assert r.status_code == 409 and r.json()["error"]["field"] == "units.it_power"
    # an ISO timestamp of the same instant is the same step: replayed
    iso = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(int(t)))
    c.post("/v1/zones/once2/actions", json={"timestamp": int(t), "observation": obs_a()}).raise_for_status()
    r = c.post("/v1/zones/once2/actions", json={"timestamp": iso + "Z", "observation": obs_a()})
    assert r.status_code == 200 and r.json()["replayed"] is True


def test_a_batch_with_a_zone_twice_serves_it_once(shared_service) -> None:
    c = shared_service.client("integrator")
    for z in ("once3", "once4"):
        make_zone(shared_service.client("operator"), z)
    t = time.time()
    hot = {"timestamp": t, "observation": obs_a(zone_air_temperature=25.3)}
    before = _repeats(c)
    steps = [{"zone_id": "once3", **hot}, {"zone_id": "once4", **hot}, {"zone_id": "once3", **hot},
             {"zone_id": "once4", "timestamp": t, "observation": obs_a(zone_air_temperature=25.4)}]  # fmt: skip
    body = c.post("/v1/actions/batch", json={"steps": steps}).json()
    one, two, one_again, conflict = body["results"]
    assert body["served"] == 3 and body["failed"] == 1
    assert one_again.pop("replayed") is True and one_again == one
    assert one["safety"]["handoff"]["state"] == "policy"
    assert conflict["status"] == 409 and conflict["error"]["field"] == "observation.zone_air_temperature"
    # the batch retried as a whole: every step is its first answer
    retry = c.post("/v1/actions/batch", json={"steps": steps[:3]}).json()["results"]
    assert all(r.pop("replayed") for r in retry) and retry == [one, two, one]
    after = _repeats(c)  # counted: one replay and one conflict in the batch, three replays in its retry
    assert (after["replayed"] - before["replayed"], after["conflict"] - before["conflict"]) == (4, 1)
    url = shared_service.env["DCOPILOT_DATABASE_URL"]
    assert len(_wait_records(url, "once3", 1)) == 1 and len(_records(url, "once4")) == 1


def _repeats(client: Any) -> dict[str, float]:
    """dcopilot_step_repeats_total by outcome, from a scrape."""
    from prometheus_client.parser import text_string_to_metric_families

    out = {"replayed": 0.0, "conflict": 0.0}
    for fam in text_string_to_metric_families(client.get("/metrics").text):
        if fam.name == "dcopilot_step_repeats":
            out.update({s.labels["outcome"]: s.value for s in fam.samples if s.name.endswith("_total")})
    return out


def test_actions_telemetry_and_operator_steps_on_an_archived_zone_say_when_and_by_whom(
    shared_service,
) -> None:
    op, it = shared_service.client("operator"), shared_service.client("integrator")
    make_zone(op, "gone1")
    assert it.post("/v1/zones/gone1/actions", json={"timestamp": time.time(), "observation": obs_a()}).status_code == 200  # fmt: skip
    assert op.delete("/v1/zones/gone1", params={"reason": "hall closed"}).status_code == 200
    single = it.post("/v1/zones/gone1/actions", json={"timestamp": time.time(), "observation": obs_a()})
    batch = it.post("/v1/actions/batch", json={"steps": [{"zone_id": "gone1", "timestamp": time.time(), "observation": obs_a()}]})  # fmt: skip
    sample = {"timestamp": time.time(), "it_power": 90.0, "workload_utilisation": 0.5}
    tele = it.post("/v1/zones/gone1/telemetry", json={"samples": [sample]})
    errors = [single.json()["error"], batch.json()["results"][0]["error"], tele.json()["error"]]
    assert single.status_code == tele.status_code == batch.json()["results"][0]["status"] == 404
    # and every operator step on the zone: a spec post, its preview, a rollback, its preview, the trust
    spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "after the archive"}
    operator_steps = [
        op.post("/v1/zones/gone1/specs", json=spec),
        op.post("/v1/zones/gone1/specs/preview", json={"psi": {"temperature_setpoint": 24}}),
        op.post("/v1/zones/gone1/specs/1/rollback", json={"reason": "back"}),
        op.post("/v1/zones/gone1/specs/1/rollback/preview", json={}),
        op.get("/v1/zones/gone1/policy-trust"),
        op.post("/v1/zones/gone1/policy-trust", json={"reason": "trust it again"}),
    ]
    for r in operator_steps:
        assert r.status_code == 404, (r.request.url, r.text)
        errors.append(r.json()["error"])
    for err in errors:
        assert err["field"] == "zone_id", err
        assert "was archived on " in err["message"] and " UTC by env:operator" in err["message"], err
    assert "does not exist" in op.post("/v1/zones/never1/specs", json=spec).json()["error"]["message"]


# --- in process: the recorder and the database ------------------------------------------------------------


def _app(url: str, **settings: Any) -> Any:
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    root = Path(__file__).resolve().parents[3]
    return TestClient(create_app(Settings(database_url=url, models_dir=root / "models", auth_disabled=True, **settings)))  # fmt: skip


def _step(zone: str, t: float) -> dict[str, Any]:
    return {"zone_id": zone, "t": t, "received_at": t, "spec_id": None, "policy_id": None, "mode": "fallback",
            "reasons": "", "overrides": "", "temperature_violation": 0.0, "humidity_violation": None,
            "observation": {}, "action": {}, "compute_us": 1.0, "meters": None, "valid_until": t + 900}  # fmt: skip


def _queued_records_of_an_archived_zone_never_land(url: str) -> None:
    """Records buffered when the zone is archived (here, and in a second replica's recorder that is not
    told) are not written after the purge; a live zone's records are, once per (zone, t)."""
    from service.actions.recorder import StepRecorder
    from service.metrics import ServiceMetrics

    with _app(url, step_flush_interval_s=3600.0, staleness_clock="zone") as client:
        for z in ("arch1", "live1"):
            client.put(f"/v1/zones/{z}", json={"family": "a"}).raise_for_status()
        app = client.app
        engine = app.state.engine  # type: ignore[attr-defined]
        replica = StepRecorder(engine, ServiceMetrics(10), 3600.0, 1000)  # another process's recorder
        served = {}
        for k in range(50):
            for z in ("arch1", "live1"):
                body = {"timestamp": T0 + 900 * k, "observation": obs_a(), "meters": {"hvac_power": 30.0 + k}}
                served[z, k] = client.post(f"/v1/zones/{z}/actions", json=body).json()
            replica.record(_step("arch1", T0 + 900 * k + 1))
        replica.record(_step("live1", T0))  # the same step as the first one recorded here: kept once
        replica.record(_step("live1", T0 + 1))
        assert app.state.recorder.buffered == 100  # type: ignore[attr-defined]
        r = client.delete("/v1/zones/arch1", params={"reason": "race"})
        assert r.status_code == 200 and r.json()["purged"]["step_records"] == 0
        app.state.recorder.stop()  # type: ignore[attr-defined]  # flushed: its thread's last write committed
        assert replica.flush() == 52
        # what was written reads back as served (JSON columns: setpoints, readings, meters)
        first = client.get("/v1/zones/live1/history", params={"limit": 1}).json()["steps"][0]
        assert first["setpoints"] == served["live1", 0]["setpoints"] and first["meters"] == {
            "hvac_power": 30.0
        }
        assert first["observation"]["it_power"] == 90.0 and first["mode"] == served["live1", 0]["mode"]
    engine = create_engine(url)  # after the app's recorder stopped (its last write committed)
    try:
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT zone_id, t FROM action_steps ORDER BY zone_id, t")).all()
    finally:
        engine.dispose()
    assert {z for z, _ in rows} == {"live1"}
    assert [t for _, t in rows] == [T0, T0 + 1] + [T0 + 900 * k for k in range(1, 50)]


def test_queued_records_of_an_archived_zone_never_land(tmp_path: Path) -> None:
    _queued_records_of_an_archived_zone_never_land(f"sqlite:///{tmp_path / 'a.db'}")


def test_queued_records_of_an_archived_zone_never_land_on_postgresql() -> None:
    _queued_records_of_an_archived_zone_never_land(postgres_url())


def test_a_write_racing_an_archive_on_postgresql_waits_and_drops_the_zone() -> None:
    """Two replicas: one archives (its transaction holds the zone's lock and has purged), the other's
    recorder writes a batch meanwhile; the write waits for the archive, sees it, and stores nothing."""
    from service.actions import repository as steps_repo
    from service.db.migrate import upgrade

    url = postgres_url()
    engine = create_engine(url)
    try:
        upgrade(engine)
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO zones (id, family, title, auto_mu, created_at, created_by, updated_at, version, "
                "revision_seq, time_zone) VALUES ('race1', 'a', '', true, now(), 't', now(), 0, 0, 'UTC')"
            ))  # fmt: skip
        archive = engine.connect()
        tx = archive.begin()
        archive.execute(text("UPDATE zones SET version = version + 1 WHERE id = 'race1'"))  # the zone lock
        archive.execute(text("DELETE FROM action_steps WHERE zone_id = 'race1'"))
        archive.execute(text("UPDATE zones SET archived_at = now(), archived_by = 'op' WHERE id = 'race1'"))
        done: list[int] = []
        writer = threading.Thread(
            target=lambda: done.append(steps_repo.insert_steps(engine, [_step("race1", T0)]))
        )
        writer.start()
        writer.join(timeout=1.0)
        assert writer.is_alive(), "the write must wait for the archive in flight"
        tx.commit()
        archive.close()
        writer.join(timeout=10)
        assert done == [0]
        with engine.connect() as conn:
            assert conn.execute(text("SELECT count(*) FROM action_steps")).scalar() == 0
    finally:
        engine.dispose()


def _migration_keeps_each_steps_first_record(url: str) -> None:
    from sqlalchemy.exc import IntegrityError

    from service.db.migrate import current, upgrade

    engine = create_engine(url)
    insert = text(
        "INSERT INTO action_steps (zone_id, t, received_at, mode, reasons, observation, action, compute_us, "
        "overrides) VALUES (:z, :t, :r, 'policy', '', '{}', :a, 1.0, '')"
    )
    try:
        upgrade(engine, "0009")
        with engine.begin() as conn:  # a retry recorded twice before 0010, and two distinct steps
            for z, t, r in (("z1", T0, 1.0), ("z1", T0, 2.0), ("z1", T0 + 900, 3.0), ("z2", T0, 4.0)):
                conn.execute(insert, {"z": z, "t": t, "r": r, "a": f'{{"r": {r}}}'})
        upgrade(engine, "0010")
        assert current(engine) == "0010"
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT zone_id, t, received_at FROM action_steps ORDER BY id")).all()
        assert [tuple(r) for r in rows] == [("z1", T0, 1.0), ("z1", T0 + 900, 3.0), ("z2", T0, 4.0)]
        with pytest.raises(IntegrityError), engine.begin() as conn:
            conn.execute(insert, {"z": "z2", "t": T0, "r": 5.0, "a": "{}"})
    finally:
        engine.dispose()


def test_migration_0010_keeps_each_steps_first_record(tmp_path: Path) -> None:
    _migration_keeps_each_steps_first_record(f"sqlite:///{tmp_path / 'old.db'}")


def test_migration_0010_keeps_each_steps_first_record_on_postgresql() -> None:
    _migration_keeps_each_steps_first_record(postgres_url())


def test_batches_give_the_event_loop_back(tmp_path: Path) -> None:
    """Two 1000-step batches posted together: another task on the loop keeps running while they are
    served (the longest it waits is a small part of one batch's time, not whole batches), both batches are
    served in full, and one after the other (the gate)."""
    import asyncio
    import gc

    import orjson

    from service.actions.routes import batch_body

    with _app(f"sqlite:///{tmp_path / 'loop.db'}", staleness_clock="zone") as client:
        spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "t"}
        for z in range(10):
            client.put(f"/v1/zones/loop{z}", json={"family": "a", "spec": spec}).raise_for_status()
        actions = client.app.state.actions  # type: ignore[attr-defined]
        raws = [
            orjson.dumps({"steps": [{"zone_id": f"loop{i % 10}", "timestamp": T0 + 900 * (b * 1000 + i),
                                     "observation": obs_a()} for i in range(1000)]})
            for b in range(2)
        ]  # fmt: skip

        async def run() -> tuple[list[float], list[float], list[bytes], float]:
            gaps: list[float] = []
            ends: list[float] = []
            done = asyncio.Event()

            async def ticker() -> None:
                last = time.perf_counter()
                while not done.is_set():
                    await asyncio.sleep(0)
                    now = time.perf_counter()
                    gaps.append(now - last)
                    last = now

            async def one(raw: bytes) -> bytes:
                out = await batch_body(actions, raw)
                ends.append(time.perf_counter())
                return out

            tick = asyncio.create_task(ticker())
            t0 = time.perf_counter()
            bodies = await asyncio.gather(*(one(r) for r in raws))
            done.set()
            await tick
            return gaps, [e - t0 for e in ends], bodies, time.perf_counter() - t0

        gc.disable()  # a full collection pauses every thread (~0.2 s here): not what this test measures
        try:
            gaps, ends, bodies, total = asyncio.run(run())
        finally:
            gc.enable()
    for body in bodies:
        out = orjson.loads(body)
        assert out["served"] == 1000 and out["failed"] == 0
    per_batch = total / 2
    assert len(gaps) > 20 and max(gaps) < per_batch / 4, ([round(g * 1e3, 1) for g in gaps], per_batch)
    assert ends[0] < 0.75 * ends[1], ends  # the first batch finished well before the second: one at a time


def test_the_recorder_checks_many_zones_in_few_statements_and_drops_an_archived_one(tmp_path: Path) -> None:
    """1,200 zones in one write: the live check is one count per 500 ids (a row fetch per zone once held
    SQLite's write lock for seconds under load, and every spec post waited); the chunk holding an
    archived zone is read row by row, and that zone's record is dropped, the others land."""
    from sqlalchemy import MetaData, Table, event

    from service.actions.repository import insert_steps

    url = f"sqlite:///{tmp_path / 'many.db'}"
    with _app(url, step_flush_interval_s=3600.0) as client:
        client.put("/v1/zones/m0", json={"family": "a"}).raise_for_status()
    engine = create_engine(url)
    try:
        zones = Table("zones", MetaData(), autoload_with=engine)
        cols = [c.name for c in zones.columns if c.name != "id"]
        with engine.begin() as conn:
            for n in range(1, 1200):
                conn.execute(text(f"INSERT INTO zones (id, {', '.join(cols)}) SELECT 'm{n}', "
                                  f"{', '.join(cols)} FROM zones WHERE id = 'm0'"))  # fmt: skip
            conn.execute(text("UPDATE zones SET archived_at = CURRENT_TIMESTAMP WHERE id = 'm700'"))
        selects: list[str] = []

        def _count(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
            if statement.lstrip().upper().startswith("SELECT"):
                selects.append(statement)

        event.listen(engine, "before_cursor_execute", _count)
        offered = insert_steps(engine, [_step(f"m{n}", T0) for n in range(1200)])
        event.remove(engine, "before_cursor_execute", _count)
        assert offered == 1199
        # 3 counts (500, 500, 200 ids), each one driver step, + the ids of the chunk holding m700
        assert len(selects) == 4 and sum("count(" in s.lower() for s in selects) == 3, selects
        with engine.connect() as conn:
            landed = {z for (z,) in conn.execute(text("SELECT zone_id FROM action_steps"))}
        assert len(landed) == 1199 and "m700" not in landed and "m1199" in landed
    finally:
        engine.dispose()


def test_an_archived_zone_leaves_no_safety_state_or_remembered_answer_behind(tmp_path: Path) -> None:
    """The hand-off, distrust window and last setpoints of an archived zone are dropped with it (ids are
    never reused, so kept state is only memory that grows with every archived zone)."""
    url = f"sqlite:///{tmp_path / 'gone.db'}"
    with _app(url) as client:
        make_zone(client, "drop1")  # type: ignore[arg-type]
        make_zone(client, "keep1")  # type: ignore[arg-type]
        for z in ("drop1", "keep1"):
            r = client.post(f"/v1/zones/{z}/actions", json={"timestamp": T0, "observation": obs_a()})
            assert r.status_code == 200, r.text
        actions = client.app.state.actions  # type: ignore[attr-defined]
        assert actions.safety.zones == 2
        assert client.delete("/v1/zones/drop1", params={"reason": "hall closed"}).status_code == 200
        assert actions.safety.zones == 1
        assert actions.safety.recent_setpoints("drop1", T0) is None
        assert actions.safety.recent_setpoints("keep1", T0) is not None
        again = client.post("/v1/zones/drop1/actions", json={"timestamp": T0, "observation": obs_a()})
        assert again.status_code == 404 and "was archived on " in again.json()["error"]["message"]
        assert actions.safety.zones == 1  # the refused step made no state
