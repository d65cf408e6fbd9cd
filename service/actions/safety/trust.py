"""A zone's trust changes the distrust guard makes (:mod:`.distrust`), as the caller persists them: the
event, the registry's and audit line's text. The state itself lives in the zone row."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum

from service.settings import Settings


class TrustEvent(StrEnum):
    """A change of a zone's trust state the safety layer makes (the registry's ``event``)."""

    DISTRUSTED = "distrusted"
    PROBATION = "probation"
    RESTORED = "restored"


@dataclass(frozen=True)
class TrustChange:
    """One trust change to persist: the event, the share that made it, the probation time (epoch s:
    when a distrusted policy is retried, or when the probation began), the failed probations so far and the
    row version it is written against."""

    event: TrustEvent
    at: float  # the step's timestamp
    share: float
    probation_at: float | None
    probation_count: int
    version: int | None = None  # the zone row version it applies to (None: not read from a row)

    def reason(self, s: Settings) -> str:
        """The registry's and the audit line's text."""
        if self.event is TrustEvent.DISTRUSTED:
            return (
                f"the zone left its SLA band on {self.share:.0%} of the steps the policy served "
                f"(more than {s.distrust_share:.0%}; {_when(self.at)}); retried on probation at "
                f"{_when(self.probation_at)} (failed probations: {self.probation_count})"
            )
        if self.event is TrustEvent.PROBATION:
            return f"probation: the policy is retried at {_when(self.at)} (failed probations: {self.probation_count})"
        return (
            f"probation passed: the zone left its band on {self.share:.0%} of the steps the policy served "
            f"({_when(self.at)})"
        )


def window_steps(s: Settings) -> int:
    """The distrust window in control steps."""
    return max(1, round(s.distrust_window_s / s.control_step_s))


def min_steps(s: Settings) -> int:
    """Steps served before the share is decided (``distrust_min_steps``, default a full window)."""
    return s.distrust_min_steps if s.distrust_min_steps is not None else window_steps(s)


def probation_wait(s: Settings, count: int) -> float:
    """Seconds from a distrust to its probation after ``count`` failed probations (doubling, bounded)."""
    return float(min(s.distrust_probation_after_s * 2.0 ** min(count, 32), s.distrust_probation_max_s))


def _when(t: float | None) -> str:
    return "never" if t is None else datetime.fromtimestamp(t, UTC).isoformat(timespec="minutes")
