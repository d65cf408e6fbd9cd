"""Guard 4, policy distrust: judged on what the policy did, over a full window, with probation
(docs/service.md, "Policy distrust").

**What counts.** A step is *judged* when the policy served the step before it; it *failed* when the zone
is outside its SLA band on it (the policy's own out-of-band steps and the hand-off's entry). The
fallback's steps (``sla_violation`` and the ``recovering`` dwell after a hand-off, sensor or clock
fallbacks) are not judged. The share is ``failed / judged`` over the last ``distrust_window_s``, decided
only once the zone has been served ``distrust_min_steps`` (default: a full window) since trust was last
given (its first step, a re-enable, a new revision, a probation's start).

**Probation.** A distrusted policy is retried ``distrust_probation_after_s`` later (doubled per failed
probation, at most ``distrust_probation_max_s``; the hand-off still guards it). Its share is then decided
after ``distrust_probation_min_steps`` judged steps: above ``distrust_share`` it is distrusted again;
``distrust_min_steps`` served steps without that restore trust (the count back to 0).

The state lives in the zone row: each change is made here at once and handed to the caller
(:attr:`DistrustState.change`) to write; the row's state is adopted when its version moves
(:func:`sync_trust`)."""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

from service.actions.safety.step import PASS, StepInputs, Verdict, fallback
from service.actions.safety.trust import TrustChange, TrustEvent, min_steps, probation_wait
from service.actions.safety.vocabulary import FallbackReason
from service.settings import Settings


@dataclass
class DistrustState:
    """The window's judged steps and the trust state."""

    history: collections.deque[tuple[float, bool]] = field(default_factory=collections.deque)  # (t, failed)
    failed: int = 0  # how many entries of history failed (a running count: O(1) per step)
    served: int = 0  # steps served since trust was last given (decides whether the share is decided)
    policy_last: bool = False  # the policy served the previous step (set by the layer after each step)
    distrusted: bool = False
    probation: bool = False
    probation_at: float | None = None  # distrusted: when it is retried; on probation: when it began
    probation_count: int = 0  # failed probations since trust was last given
    version: int | None = None  # the zone version the trust state was read at
    share: float = 0.0  # the share of the window's judged steps that failed
    change: TrustChange | None = None  # the trust change made on this step (the caller persists it)

    @property
    def newly(self) -> bool:  # distrusted on this step
        return self.change is not None and self.change.event is TrustEvent.DISTRUSTED

    def restart(self) -> None:
        """Trust given (or a probation begun): the window starts afresh."""
        self.history.clear()
        self.failed = self.served = 0
        self.share = 0.0


def _judge(d: DistrustState, x: StepInputs, s: Settings) -> None:
    """Count this step in the window when the policy served the one before it."""
    t, h = x.timestamp, d.history
    if d.policy_last and (x.t_v is not None or x.h_v is not None):
        bad = (x.t_v or 0.0) > 0.0 or (x.h_v or 0.0) > 0.0
        h.append((t, bad))
        d.failed += bad
    while h and h[0][0] <= t - s.distrust_window_s:  # steps that fell out of the window
        d.failed -= h.popleft()[1]
    d.share = d.failed / len(h) if h else 0.0


def _change(d: DistrustState, event: TrustEvent, t: float, share: float) -> TrustChange:
    """The change to persist, against the row version this state was read at; the state then expects the
    version the write makes (so that a second change before the row is read again is not refused)."""
    version = d.version
    d.version = None if version is None else version + 1
    return TrustChange(event, t, share, d.probation_at, d.probation_count, version)


def distrust_guard(d: DistrustState, x: StepInputs, s: Settings) -> Verdict:
    """Judge the step, then move the trust state (:class:`TrustEvent`: distrust once decided and above
    ``distrust_share``; probation when its time comes; restored after a passed probation) and give
    ``policy_distrusted`` while distrusted."""
    t = x.timestamp
    d.change = None
    if d.distrusted and d.probation_at is not None and t >= d.probation_at:
        d.distrusted, d.probation, d.probation_at = False, True, t
        d.restart()
        d.change = _change(d, TrustEvent.PROBATION, t, 0.0)
    if not d.distrusted:
        _judge(d, x, s)
        d.served += 1
        judged = len(d.history) >= s.distrust_probation_min_steps
        decided = judged if d.probation else d.served >= min_steps(s)
        if decided and d.share > s.distrust_share:
            d.probation_count += d.probation  # a failed probation
            d.distrusted, d.probation = True, False
            d.probation_at = t + probation_wait(s, d.probation_count)
            d.change = _change(d, TrustEvent.DISTRUSTED, t, d.share)
        elif d.probation and judged and d.served >= min_steps(s):
            d.probation, d.probation_at, d.probation_count = False, None, 0
            d.change = _change(d, TrustEvent.RESTORED, t, d.share)
    if not d.distrusted:
        return PASS
    zone = x.zone_id
    return fallback(
        FallbackReason.POLICY_DISTRUSTED,
        f"the zone left its SLA band on {d.share:.0%} of the steps the policy served in the last "
        f"{s.distrust_window_s / 3600:g} h (more than {s.distrust_share:.0%}): the fallback serves until the "
        f"policy is retried on probation at t={d.probation_at:.0f}, an operator re-enables it "
        f"(POST /v1/zones/{zone}/policy-trust) or a new spec revision is activated",
    )


def served(d: DistrustState, by_policy: bool) -> None:
    """After each step (the layer): whether the policy served it (the next step is then judged)."""
    d.policy_last = by_policy


def sync_trust(
    d: DistrustState,
    version: int,
    distrusted: bool,
    probation_at: float | None = None,
    probation_count: int = 0,
) -> bool:
    """Adopt the zone row's trust state when its version moves (re-enable, new revision, another process's
    distrust or probation); True when it re-enabled the policy here (the caller resets the hand-off latch).
    ``probation_at``: distrusted, when it is retried; trusted, set while on probation (since when).

    This process's own changes move ``d.version`` ahead of the row it read (:func:`_change`): an older
    version is a row read before they were written (ignored); the same version with another state means a
    write was refused because the zone moved on (a re-enable won the race): the row's state is adopted."""
    probation = not distrusted and probation_at is not None
    if d.version is not None:
        same = (d.distrusted, d.probation, d.probation_count) == (
            distrusted,
            probation,
            probation_count,
        ) and (
            (d.probation_at is None) == (probation_at is None)
            and abs((d.probation_at or 0.0) - (probation_at or 0.0)) < 1e-3
        )
        if version < d.version or (version == d.version and same):
            return False
    d.version = version
    enabled = d.distrusted and not distrusted
    if enabled or (probation and not d.probation) or (not distrusted and not probation and d.probation):
        d.restart()  # trust given, or a probation another process began
    d.distrusted, d.probation = distrusted, probation
    d.probation_at, d.probation_count = probation_at, probation_count
    return enabled and not probation
