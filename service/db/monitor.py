"""The database monitor: one background thread that knows, at any moment and without waiting, whether
the database answers.

Every ``db_probe_interval_s`` it runs ``SELECT 1`` and then the upkeep jobs registered with it (the policy
cache's cross-process version check). Before each database call it notes the time the call started, so
a call that does not come back (a stopped server refuses at once; a frozen one, e.g. SIGSTOP, never
answers and no driver timeout fires) marks the database **hung** once it has been in flight longer than
``db_hung_after_s``. Readiness, the 503 refusals and the skipped version checks read :meth:`state`,
which only reads memory: nothing on the event loop ever waits for the database.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from sqlalchemy import Connection, Engine, text

from service.metrics import ServiceMetrics

log = logging.getLogger("dcopilot.db")


@dataclass(frozen=True)
class DbState:
    ok: bool
    detail: str  # "ok" | "unreachable: <error>" | "hung: no answer for N s" | "starting"


class DatabaseMonitor:
    def __init__(
        self, engine: Engine, metrics: ServiceMetrics, interval_s: float, hung_after_s: float
    ) -> None:
        self._engine, self._metrics = engine, metrics
        self._interval, self._hung_after = interval_s, hung_after_s
        self._jobs: list[Callable[[Connection], None]] = []
        self._in_flight_since: float | None = None
        self._error: str | None = None
        self._last_ok: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def add_job(self, job: Callable[[Connection], None]) -> None:
        """Run ``job(connection)`` after every successful probe (same thread, same hung detection)."""
        self._jobs.append(job)

    def state(self) -> DbState:
        since = self._in_flight_since
        if since is not None and time.monotonic() - since > self._hung_after:
            return DbState(False, f"hung: no answer for {time.monotonic() - since:.0f} s")
        if self._error is not None:
            return DbState(False, f"unreachable: {self._error}")
        if self._last_ok is None:
            return DbState(False, "starting")
        return DbState(True, "ok")

    @property
    def ok(self) -> bool:
        return self.state().ok

    def probe_once(self) -> None:
        """One probe and the upkeep jobs (also called once at start-up, before serving)."""
        self._in_flight_since = time.monotonic()
        try:
            with self._engine.connect() as conn:
                conn.execute(text("SELECT 1"))
                self._last_ok, self._error = time.monotonic(), None
                self._in_flight_since = None
                for job in self._jobs:
                    self._in_flight_since = time.monotonic()
                    job(conn)
                    self._in_flight_since = None
        except Exception as exc:  # any driver error: the database is not usable now
            if self._error is None:
                log.error("database unreachable: %s: %s", type(exc).__name__, exc)
            self._error = type(exc).__name__
        finally:
            self._in_flight_since = None

    def _run(self) -> None:
        while not self._stop.wait(self._interval):
            was_ok = self._error is None
            self.probe_once()
            if not was_ok and self._error is None:
                log.warning("database reachable again")

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="dcopilot-db-monitor", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
