"""Interactive requests go ahead of batch work: the batch's yield idles while one is in flight (bounded),
the front door counts every request but a batch, SQLite's write lock passes from the step recorder to a
waiting writer through the write gate (not the busy handler's sleeps), and the interpreter settings the
service applies at start-up are restored when it stops."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.exc import OperationalError

from service import interpreter
from service.actions.fast_path import ControlFastPath
from service.actions.priority import MAX_PAUSE_S, Foreground
from service.actions.routes import BATCH_TEMPLATE
from service.db.write_gate import WriteGate


def test_a_batch_yield_idles_while_an_interactive_request_is_in_flight_and_not_longer() -> None:
    fg = Foreground()

    async def timed() -> float:
        t0 = time.perf_counter()
        await fg.give_way()
        return time.perf_counter() - t0

    assert asyncio.run(timed()) < 0.005  # nobody waiting: the loop back at once
    fg.enter()
    assert fg.busy
    paused = asyncio.run(timed())
    assert MAX_PAUSE_S * 0.9 <= paused < MAX_PAUSE_S + 0.05  # idles, but the batch is never stopped

    async def answered_meanwhile() -> float:
        loop = asyncio.get_running_loop()
        loop.call_later(0.004, fg.leave)  # the interactive request is answered after 4 ms
        return await timed()

    assert 0.003 < asyncio.run(answered_meanwhile()) < MAX_PAUSE_S * 0.75
    assert not fg.busy


def test_the_recorder_waits_between_writes_while_requests_are_in_flight() -> None:
    fg, stop = Foreground(), threading.Event()
    t0 = time.perf_counter()
    fg.wait_idle(stop)
    assert time.perf_counter() - t0 < 0.005
    fg.enter()
    t0 = time.perf_counter()
    fg.wait_idle(stop)
    assert time.perf_counter() - t0 >= MAX_PAUSE_S * 0.9
    stop.set()
    t0 = time.perf_counter()
    fg.wait_idle(stop)  # stopping: no wait
    assert time.perf_counter() - t0 < 0.005


@pytest.mark.parametrize(
    ("method", "path", "counted"),
    [
        ("POST", "/v1/zones/z1/specs", True),
        ("GET", "/v1/zones/z1", True),
        ("GET", "/metrics", True),
        ("GET", BATCH_TEMPLATE, False),  # the batch route (any method) is the bulk work itself
    ],
)
def test_the_front_door_counts_every_request_but_a_batch_as_interactive(
    method: str, path: str, counted: bool
) -> None:
    fg = Foreground()
    seen: list[bool] = []

    async def inner(scope: Any, receive: Any, send: Any) -> None:
        seen.append(fg.busy)

    app = SimpleNamespace(state=SimpleNamespace(actions=SimpleNamespace(foreground=fg)))
    door = ControlFastPath(inner, app)
    scope = {"type": "http", "method": method, "path": path, "headers": []}
    asyncio.run(door(scope, None, None))
    assert seen == [counted]
    assert not fg.busy  # released once answered


def _locked_engine(url: str) -> Any:
    """A connection that finds the write lock taken fails at once (busy timeout 0)."""
    return create_engine(url, connect_args={"timeout": 0.0, "check_same_thread": False})


def test_a_writer_waits_on_the_gate_for_the_recorders_commit_instead_of_failing(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'gate.db'}"
    setup = create_engine(url)
    with setup.begin() as conn:
        conn.exec_driver_sql("PRAGMA journal_mode=WAL")
        conn.exec_driver_sql("CREATE TABLE t (id INTEGER PRIMARY KEY, v INTEGER)")
        conn.exec_driver_sql("INSERT INTO t VALUES (1, 0)")
    setup.dispose()
    recorder, writer = _locked_engine(url), _locked_engine(url)
    gate = WriteGate(writer, timeout_s=5.0)
    holding, committed = threading.Event(), []

    def record(hold_s: float, gated: bool) -> None:
        """The recorder's transaction as ``insert_steps`` runs it: the gate from the lock to the commit."""
        with contextlib.ExitStack() as stack:
            with recorder.begin() as conn:
                conn.exec_driver_sql("BEGIN IMMEDIATE")
                if gated:
                    stack.enter_context(gate.held())
                holding.set()
                time.sleep(hold_s)
                conn.exec_driver_sql("UPDATE t SET v = v + 1")
            committed.append(time.perf_counter())

    # without the gate, the writer meets the lock and (busy timeout 0) fails: what the gate prevents
    th = threading.Thread(target=record, args=(0.3, False))
    th.start()
    holding.wait(5)
    with pytest.raises(OperationalError, match="locked"), writer.begin() as conn:
        conn.execute(text("UPDATE t SET v = v + 10"))
    th.join()
    holding.clear()
    # with it, the writer's statement waits for the recorder's commit and then has the lock at once
    th = threading.Thread(target=record, args=(0.3, True))
    th.start()
    holding.wait(5)
    with writer.begin() as conn:
        conn.execute(text("UPDATE t SET v = v + 10"))
        started = time.perf_counter()
    th.join()
    assert started >= committed[-1]
    with writer.connect() as conn:
        assert conn.execute(text("SELECT v FROM t")).scalar_one() == 12  # both writes of each kind, once
    recorder.dispose()
    writer.dispose()


def test_the_interpreter_settings_apply_at_start_and_are_restored_at_stop() -> None:
    before_thresholds, before_interval = gc.get_threshold(), sys.getswitchinterval()
    kept = [object() for _ in range(10)]
    previous = interpreter.tune(freeze=True, young_threshold=40_000, switch_interval_s=0.002)
    try:
        assert gc.get_threshold()[0] == 40_000
        assert sys.getswitchinterval() == pytest.approx(0.002)
        assert gc.get_freeze_count() > len(kept)  # the heap so far is out of the collector's scans
    finally:
        interpreter.release(previous)
    assert gc.get_threshold() == before_thresholds
    assert sys.getswitchinterval() == pytest.approx(before_interval)
    assert gc.get_freeze_count() == 0
