"""Step records are written off the hot path: buffered in memory, inserted in batches by a thread.

The buffer is bounded (``DCOPILOT_STEP_QUEUE_MAX`` records, 100,000 by default: ~28 hours of one step per
15 minutes for 1,000 zones). A batch that cannot be written (database stopped, hung, failing) stays at
the head of the buffer and is retried every ``step_flush_interval_s`` (doubling up to 5 s) until the
database answers again: an outage loses nothing while the buffer has room. Past the bound, new records are
dropped and counted (``dcopilot_step_records_dropped_total``) rather than slowing the control step down.
A crash loses what is buffered (at most ``step_flush_interval_s`` of records while the database is up).
Stopping the recorder flushes what it can. An archived zone's records are dropped: those still buffered
here (:meth:`forget`, called at the archive) and, for any replica, those whose write meets the archive
(:func:`repository.insert_steps` checks the zone is live in the insert's transaction), so none lands
after the archive's purge. The same thread writes the safety layer's trust changes to the zone row
(:meth:`trust`: distrusted, probation, restored; retried like a batch while the database is away), so no
control step waits for the database. Interactive requests go first: while one is in flight the recorder
waits before each write (:mod:`service.actions.priority`, at most 20 ms); on SQLite it writes at most
``SQLITE_BATCH`` records per transaction and holds the write gate from the lock to the commit
(:mod:`service.db.write_gate`), so a spec post waits for one short transaction, not for a long one.
"""

from __future__ import annotations

import collections
import logging
import threading
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine

from service import audit
from service.actions import repository as repo
from service.actions.priority import Foreground
from service.metrics import ServiceMetrics

if TYPE_CHECKING:
    from service.actions.safety.trust import TrustChange
    from service.db.write_gate import WriteGate

log = logging.getLogger("dcopilot.actions")
BATCH = 5000  # records per write transaction (PostgreSQL: row locks, nobody waits for it)
SQLITE_BATCH = 250  # SQLite: a transaction holds the one write lock that spec posts and zone changes wait for
MAX_BACKOFF_S = 5.0
RECENT_PER_ZONE = 16  # served steps per zone kept in memory for telemetry (written ones are read back)


class StepRecorder:
    def __init__(
        self,
        engine: Engine,
        metrics: ServiceMetrics,
        interval_s: float,
        max_queue: int,
        foreground: Foreground | None = None,
        gate: WriteGate | None = None,
    ) -> None:
        self._engine, self._metrics = engine, metrics
        self.foreground = foreground or Foreground()  # between two writes, interactive requests go first
        self._gate = gate  # SQLite: held by each write, which blocks every other writer (db.write_gate)
        self._batch = SQLITE_BATCH if engine.dialect.name == "sqlite" else BATCH
        self._interval, self._max = interval_s, max_queue
        self._queue: collections.deque[dict[str, Any]] = collections.deque()
        self._trust: collections.deque[tuple[str, int, TrustChange, str]] = collections.deque()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._failing = False
        self._recent: dict[str, collections.deque[tuple[float, dict[str, float]]]] = {}
        self._archived: set[str] = set()  # zones archived while this process ran (ids are never reused)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="dcopilot-step-recorder", daemon=True)
        self._thread.start()

    def record(self, row: dict[str, Any]) -> None:
        if row["zone_id"] in self._archived:
            return
        recent = self._recent.get(row["zone_id"])
        if recent is None:
            recent = self._recent.setdefault(row["zone_id"], collections.deque(maxlen=RECENT_PER_ZONE))
        recent.append((float(row["t"]), dict(row["action"])))
        if len(self._queue) >= self._max:
            self._metrics.step_records_dropped.inc()
            return
        self._queue.append(row)

    def recent(self, zone_id: str) -> list[tuple[float, dict[str, float]]]:
        """This process's last served steps of a zone (step time, setpoints), including any not yet
        written: telemetry pairs each sample with the airflow served before it, often milliseconds ago."""
        return list(self._recent.get(zone_id, ()))

    def forget(self, zone_id: str) -> None:
        """The zone was archived: its buffered records are not written (nor any recorded later)."""
        self._archived.add(zone_id)
        self._recent.pop(zone_id, None)
        self._wake.set()

    @property
    def buffered(self) -> int:
        return len(self._queue)

    def trust(self, zone_id: str, version: int, change: TrustChange, reason: str) -> None:
        """Queue the write of a zone's trust change (read at ``version``; skipped if the zone moved on)."""
        self._trust.append((zone_id, version, change, reason))
        self._wake.set()

    def _write_trust(self) -> None:
        while self._trust:
            zone_id, version, change, reason = self._trust[0]
            try:
                if repo.apply_trust_change(self._engine, zone_id, version, change, reason):
                    level = logging.WARNING if change.event == "distrusted" else logging.INFO
                    audit.record(f"trust.{change.event}", "safety-layer", reason, level=level, zone=zone_id)
            except Exception as exc:
                log.error(
                    "could not store the trust change of zone %s (%s); retried", zone_id, type(exc).__name__
                )
                return
            self._trust.popleft()

    def flush(self) -> int:
        """Write one batch; on failure put it back at the head of the buffer. Returns the rows taken off the
        buffer for good (written, or dropped as archived)."""
        self._write_trust()
        rows: list[dict[str, Any]] = []
        while self._queue and len(rows) < self._batch:
            rows.append(self._queue.popleft())
        taken = len(rows)
        if self._archived:
            rows = [r for r in rows if r["zone_id"] not in self._archived]
        written = 0 if rows else taken  # "written": taken off the buffer for good
        if rows:
            try:
                repo.insert_steps(self._engine, rows, self._gate)
                written = taken
                if self._failing:
                    log.warning("step records are being written again")
                self._failing = False
            except Exception as exc:
                self._queue.extendleft(reversed(rows))  # oldest first again, ahead of newer records
                self._metrics.step_write_failures.inc()
                if not self._failing:
                    log.error(
                        "could not store %d step records (%s); they stay buffered and are retried",
                        len(rows),
                        type(exc).__name__,
                    )
                self._failing = True
                over = len(self._queue) - self._max
                for _ in range(max(0, over)):  # records appended meanwhile may overshoot the bound
                    self._queue.pop()
                    self._metrics.step_records_dropped.inc()
        self._metrics.step_queue.set(len(self._queue))
        return written

    def _run(self) -> None:
        wait = self._interval
        while not self._stop.is_set():
            self._wake.wait(wait)
            self._wake.clear()
            self.foreground.wait_idle(self._stop)
            while self.flush() >= self._batch:
                self.foreground.wait_idle(self._stop)
            wait = min(wait * 2, MAX_BACKOFF_S) if self._failing else self._interval

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        while self._queue and self.flush():
            pass
