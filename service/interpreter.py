"""The interpreter tuned for a latency-bound server: collector pauses and GIL hand-offs kept short.

One worker serves every request on one event loop, and all its Python runs under one GIL. Measured under
four clients posting 1000-step batches (``scripts/bench_loop.py``, docs/service.md "Batches and the
event loop"), three interpreter defaults made the tail of spec posts and single actions:

- **Full collections.** CPython's generation-2 collections scanned the start-up heap (torch, the
  artefacts' modules, the schemas, the ORM's metadata: ~140,000 objects) and the zones' state, 90-260 ms
  each with every thread stopped, nine in 16 s. After start-up the heap is collected once and frozen
  (``gc.freeze``: out of every later scan, still freed by reference counting).
- **Young collections every 700 allocations.** A batch allocates tens of thousands of containers; each
  young collection promoted the batch's live objects towards the old generations, which made the full
  collections frequent. The young threshold is raised (``DCOPILOT_GC_YOUNG_THRESHOLD``, 50,000): the
  batch's objects die young, the few young collections take ~5 ms.
- **The switch interval** (``DCOPILOT_SWITCH_INTERVAL_S``, CPython's 5 ms by default). A thread back from
  the database waits up to one interval for the GIL after each statement while a batch runs (a 15-row
  recorder transaction held SQLite's write lock ~50 ms before the write gate, :mod:`service.db.write_gate`).
  1 ms shortened that but cost ~37 % of the batch rate (more GIL hand-offs between the loop and the
  recorder: 5,523 against 8,747 zone-actions/s, ``scripts/bench_service.py``); with the gate and
  :mod:`service.actions.priority` the 5 ms default meets the latency bars, so it stays, as a setting.

:func:`tune` applies them when the app starts and :func:`release` restores the interpreter's previous
settings when it stops (an app started and stopped inside one process, as in the tests, leaves the
process as it found it, and nothing frozen behind).
"""

from __future__ import annotations

import gc
import logging
import sys
import time
from dataclasses import dataclass

log = logging.getLogger("dcopilot.service")


@dataclass(frozen=True)
class Previous:
    """What :func:`tune` changed, to restore."""

    thresholds: tuple[int, int, int]
    switch_interval_s: float
    froze: bool


def tune(freeze: bool, young_threshold: int, switch_interval_s: float) -> Previous:
    """Apply the server's interpreter settings; returns the previous ones for :func:`release`."""
    t0, t1, t2 = gc.get_threshold()
    previous = Previous((t0, t1, t2), sys.getswitchinterval(), freeze)
    sys.setswitchinterval(switch_interval_s)
    gc.set_threshold(young_threshold, t1, t2)
    if freeze:
        start = time.perf_counter()
        gc.collect()
        gc.freeze()
        log.info(
            "start-up heap frozen: %d objects out of the collector's scans (%.0f ms)",
            gc.get_freeze_count(),
            (time.perf_counter() - start) * 1e3,
        )
    return previous


def release(previous: Previous) -> None:
    """The interpreter as it was before :func:`tune`; the frozen heap back to the collector."""
    if previous.froze:
        gc.unfreeze()
    gc.set_threshold(*previous.thresholds)
    sys.setswitchinterval(previous.switch_interval_s)
