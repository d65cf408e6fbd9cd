"""SQLite's one write lock handed from the step recorder to a waiting writer without oversleeping.

SQLite lets one transaction write at a time. A writer that finds the lock taken sleeps in the busy
handler's growing steps (1, 2, 5, 10, 15, 20, 25, ... ms), so it may wake tens of ms after the lock was
free. In one process the writer that holds the lock longest is the step recorder (a transaction of up to
``recorder.SQLITE_BATCH`` records, ~5-60 ms under load), and the writers that wait are requests: a spec post, a
zone change, telemetry. The recorder holds this gate from the moment it has the write lock until its
commit has returned (:meth:`WriteGate.held`); any other connection's write statement first waits on the
gate (woken the moment it opens, for at most the busy timeout), then asks SQLite, which is then free.
Writers in other processes sharing the file still meet the busy handler alone.

The recorder takes the gate only *after* ``BEGIN IMMEDIATE`` has given it the lock, so while it holds the
gate no other transaction can be part-way through its writes: a writer never waits on the gate while it
holds SQLite's lock (no deadlock). The gate is re-entrant for the recorder's own statements.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

from sqlalchemy import Engine, event

_WRITES = ("INSERT", "UPDATE", "DELETE", "REPLAC")


class WriteGate:
    def __init__(self, engine: Engine, timeout_s: float) -> None:
        self._lock = threading.RLock()
        self._timeout = timeout_s
        event.listen(engine, "before_cursor_execute", self._before_execute)

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Hold the gate (call with SQLite's write lock already taken, release after the commit)."""
        with self._lock:
            yield

    def _before_execute(self, _conn: Any, _cursor: Any, statement: str, *_args: Any) -> None:
        if statement[:6] in _WRITES and self._lock.acquire(timeout=self._timeout):
            self._lock.release()  # open: the recorder has committed (or this thread holds the gate)
