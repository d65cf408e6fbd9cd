"""Guard 2, the clock: a stale (or far future) timestamp puts the fallback in charge for that step.

``server`` clock (``DCOPILOT_STALENESS_CLOCK``): the age against the wall clock. ``zone`` clock: the age
against the zone's newest timestamp; when one bad timestamp made the zone clock jump ahead,
:data:`REANCHOR_STEPS` consecutive steps that agree with each other (in order, less than ``stale_after_s``
apart) and carry on from the clock before the jump re-anchor it instead of pinning the zone in fallback.
Old readings behind a clock that advanced step by step (a gateway replaying a buffer) stay stale.
"""

from __future__ import annotations

from dataclasses import dataclass

from service.actions.safety.step import PASS, StepInputs, Verdict, fallback
from service.actions.safety.vocabulary import FallbackReason
from service.settings import Settings

REANCHOR_STEPS = 3  # zone clock: consecutive agreeing steps behind it that re-anchor it
RECENT_STEPS = 2  # the last served setpoints describe the plant for this many control steps


@dataclass
class ClockState:
    """The zone's clock as this process has seen it."""

    last_t: float | None = None  # the zone's newest timestamp
    behind_t: float | None = None  # the last step that was behind the zone's newest time
    behind_n: int = 0  # how many consecutive such steps agree with each other
    jumped_from: float | None = None  # its time before its last jump ahead (a possible slip)


def clock_guard(c: ClockState, x: StepInputs, s: Settings) -> Verdict:
    """``stale`` when the timestamp is too old or too far ahead; a slipped zone clock re-anchors."""
    ts = x.timestamp
    if s.staleness_clock == "server":
        age = x.now - ts
        if age > s.stale_after_s or -age > s.max_clock_skew_s:
            return fallback(
                FallbackReason.STALE,
                f"timestamp is {age:+.0f} s from the server clock (stale after {s.stale_after_s:g} s, "
                f"future skew {s.max_clock_skew_s:g} s)",
            )
        return PASS
    if c.last_t is None or c.last_t - ts <= s.stale_after_s:
        c.behind_t, c.behind_n = None, 0
        return PASS
    if c.behind_t is not None and 0 <= ts - c.behind_t <= s.stale_after_s:
        c.behind_n += 1
    else:
        c.behind_n = 1
    c.behind_t = ts
    # only a clock that jumped ahead re-anchors, and only to steps that carry on from where it was before
    # the jump: a gateway replaying old readings behind a clock that advanced step by step stays stale for
    # as long as it does so
    slipped = c.jumped_from is not None and ts >= c.jumped_from
    if slipped and c.behind_n >= REANCHOR_STEPS:
        c.last_t, c.behind_t, c.behind_n, c.jumped_from = ts, None, 0, None
        return PASS
    return fallback(
        FallbackReason.STALE,
        f"timestamp is {c.last_t - ts:.0f} s older than the zone's newest observation (stale after "
        f"{s.stale_after_s:g} s; {REANCHOR_STEPS - c.behind_n} more consecutive steps like this re-anchor "
        "the zone clock)",
    )


def advance(c: ClockState, timestamp: float, s: Settings) -> None:
    """After the step: the zone's newest time moves forward (never back); a jump ahead is remembered."""
    if c.last_t is not None and timestamp - c.last_t > s.stale_after_s:
        c.jumped_from = c.last_t  # a jump ahead: a later run of agreeing steps may re-anchor
    c.last_t = timestamp if c.last_t is None else max(c.last_t, timestamp)


def recent(c: ClockState, timestamp: float, s: Settings) -> bool:
    """Whether setpoints served at the zone's newest time still describe the plant at ``timestamp``:
    within :data:`RECENT_STEPS` control steps (the one rule for the last served setpoints)."""
    return c.last_t is not None and timestamp - c.last_t <= RECENT_STEPS * s.control_step_s
