"""Progress and a time estimate for a long evaluation: one line per finished stage with the elapsed time and
the time left, from measured stage times scaled by how fast this machine has been so far.

The estimates are the wall times measured for the full budget on the 2-core machine
(docs/evaluation.md, "The command"); a cached stage takes about nothing, so a rerun's estimate falls as
soon as the first cached stages finish (the scale is clamped so one outlier cannot swing it far).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

# full budget, one family, measured 2026-12-25 on the 2-core machine (two evaluation processes side by
# side): mean wall seconds per stage over the five families; figures = family a's Figs. 7, 8, 10, 11
FULL_STAGE_S: dict[str, float] = {
    "pid": 11.0,
    "fixed_drl": 61.0,
    "cpn": 1.0,
    "abl": 161.0,
    "piecewise": 181.0,
    "dcopilot_small": 176.0,
    "dcopilot": 1.0,
    "maml": 216.0,
    "pearl": 246.0,
    "oracle": 219.0,
    "mpc": 130.0,
    "figures": 140.0,  # per family: a's 696 s, the others' figure data is read from the methods' runs
    "transfer": 10.0,
}
DEFAULT_STAGE_S = 60.0
SCALE_RANGE = (0.2, 5.0)


def _hms(seconds: float) -> str:
    s = int(max(0.0, seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class Progress:
    """The planned ``stages`` ((family, stage) pairs) of one run; :meth:`done` logs each as it ends."""

    stages: Sequence[tuple[str, str]]
    log: Callable[[str], None] = print
    estimate_s: dict[str, float] = field(default_factory=lambda: dict(FULL_STAGE_S))
    clock: Callable[[], float] = time.perf_counter
    _t0: float = field(init=False)
    _done: list[tuple[str, str]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self._t0 = self.clock()
        self.log(f"plan: {len(self.stages)} stages, about {_hms(self.estimate())} on 2 cores (estimate)")

    def _est(self, stage: str) -> float:
        return self.estimate_s.get(stage, DEFAULT_STAGE_S)

    def estimate(self) -> float:
        """Seconds left: the remaining stages' estimates scaled by measured / estimated so far."""
        left = [s for s in self.stages if s not in self._done]
        rest = sum(self._est(stage) for _, stage in left)
        est_done = sum(self._est(stage) for _, stage in self._done)
        if est_done <= 0:
            return rest
        lo, hi = SCALE_RANGE
        scale = min(max((self.clock() - self._t0) / est_done, lo), hi)
        return rest * scale

    def done(self, family: str, stage: str, note: str = "") -> None:
        """Stage ``stage`` of ``family`` ended (ran, was cached, failed or was skipped)."""
        if (family, stage) not in self._done:
            self._done.append((family, stage))
        n = len(self._done)
        self.log(
            f"[{n}/{len(self.stages)}] {family} {stage}{' ' + note if note else ''}: elapsed "
            f"{_hms(self.clock() - self._t0)}, about {_hms(self.estimate())} left"
        )
