"""Step records are written off the hot path: queued in memory, inserted in batches by a thread.

A crash loses at most ``step_flush_interval_s`` of records; a full queue drops (and counts) records
rather than slowing the control step down. Stopping the recorder flushes what is queued.
"""

from __future__ import annotations

import collections
import logging
import threading
from typing import Any

from sqlalchemy import Engine

from service.actions import repository as repo
from service.metrics import ServiceMetrics

log = logging.getLogger("dcopilot.actions")


class StepRecorder:
    def __init__(self, engine: Engine, metrics: ServiceMetrics, interval_s: float, max_queue: int) -> None:
        self._engine, self._metrics = engine, metrics
        self._interval, self._max = interval_s, max_queue
        self._queue: collections.deque[dict[str, Any]] = collections.deque()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="dcopilot-step-recorder", daemon=True)
        self._thread.start()

    def record(self, row: dict[str, Any]) -> None:
        if len(self._queue) >= self._max:
            self._metrics.step_records_dropped.inc()
            return
        self._queue.append(row)

    def flush(self) -> int:
        rows = []
        while self._queue and len(rows) < 5000:
            rows.append(self._queue.popleft())
        if rows:
            try:
                repo.insert_steps(self._engine, rows)
            except Exception:
                log.exception("could not store %d step records", len(rows))
                self._metrics.step_records_dropped.inc(len(rows))
        self._metrics.step_queue.set(len(self._queue))
        return len(rows)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self._interval)
            self._wake.clear()
            while self.flush() >= 5000:
                pass

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        while self.flush():
            pass
