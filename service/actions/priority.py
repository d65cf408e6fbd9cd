"""Interactive requests go ahead of batch work.

One worker serves every request on one event loop, and all its Python runs under one GIL. A 1000-step
batch is ~100 ms of Python; it yields the loop every ``YIELD_AFTER_S`` (:mod:`service.actions.routes`),
but a spec post (a sync route, run in the thread pool) still has to win the GIL against the loop and the
step recorder's thread at every switch interval, and waited a second and more behind four batch clients.
:class:`Foreground` counts the requests in flight that are not batches (the control path's front door,
:class:`service.actions.fast_path.ControlFastPath`, sees every request). While any is in flight a batch,
at each of its yields, idles the loop (polling every ``POLL_S``, at most ``MAX_PAUSE_S`` per yield) instead
of taking it back at once, and the recorder waits between two write transactions: the interactive request
runs without a competitor. Bulk work pays only while interactive requests are in flight, and never stops:
it serves ``YIELD_AFTER_S`` between two pauses.
"""

from __future__ import annotations

import asyncio
import threading
import time

POLL_S = 0.001
MAX_PAUSE_S = 0.02  # a batch serves >= YIELD_AFTER_S (2 ms) per 22 ms while interactive requests keep coming


class Foreground:
    """The count of interactive requests in flight (changed on the event loop, read from any thread)."""

    def __init__(self) -> None:
        self._n = 0
        self._lock = threading.Lock()  # enter/leave run on the loop; the lock keeps the count exact anyway

    @property
    def busy(self) -> bool:
        return self._n > 0

    def enter(self) -> None:
        with self._lock:
            self._n += 1

    def leave(self) -> None:
        with self._lock:
            self._n -= 1

    async def give_way(self) -> None:
        """A batch's yield: the loop to others now, and idle while interactive requests are in flight."""
        await asyncio.sleep(0)
        until = time.perf_counter() + MAX_PAUSE_S
        while self._n > 0 and time.perf_counter() < until:
            await asyncio.sleep(POLL_S)

    def wait_idle(self, stop: threading.Event) -> None:
        """The recorder's pause between two writes (a thread): until no interactive request is in flight,
        at most ``MAX_PAUSE_S``, or until ``stop``."""
        until = time.perf_counter() + MAX_PAUSE_S
        while self._n > 0 and time.perf_counter() < until and not stop.is_set():
            stop.wait(POLL_S)
