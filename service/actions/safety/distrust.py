"""Guard 4, policy distrust: when the fallback served (for the SLA) more than ``distrust_share`` of the
control steps of the last ``distrust_window_s``, the zone stays on the fallback until an operator re-enables
the policy or a new spec revision is activated. The flag lives in the zone row (shared by every process);
this process sets it locally at once (:attr:`DistrustState.newly`: the caller writes it asynchronously) and
adopts the row's flag when the row's version moves (:func:`sync_trust`)."""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

from service.actions.safety.step import PASS, StepInputs, Verdict, fallback
from service.actions.safety.vocabulary import SLA_REASONS, FallbackReason
from service.settings import Settings


@dataclass
class DistrustState:
    """The window's SLA-fallback steps and the trust flag."""

    history: collections.deque[tuple[float, bool]] = field(default_factory=collections.deque)
    fallbacks: int = 0  # how many entries of history are True (a running count: O(1) per step)
    distrusted: bool = False
    version: int | None = None  # the zone version the trust state was read at
    share: float = 0.0  # this step's share of the window the fallback served for the SLA
    newly: bool = False  # distrusted on this step


def window_steps(s: Settings) -> int:
    """The distrust window in control steps (the share's denominator)."""
    return max(1, round(s.distrust_window_s / s.control_step_s))


def distrust_guard(d: DistrustState, x: StepInputs, s: Settings) -> Verdict:
    """Count this step in the rolling window (an SLA fallback if an earlier guard said so) and set the
    flag (``newly``) when the share first exceeds ``distrust_share``; then ``policy_distrusted`` while the
    flag is set."""
    t, h = x.timestamp, d.history
    sla = any(r in SLA_REASONS for r in x.reasons)
    h.append((t, sla))
    d.fallbacks += sla
    while h and h[0][0] <= t - s.distrust_window_s:  # steps that fell out of the window
        d.fallbacks -= h.popleft()[1]
    d.share = d.fallbacks / max(1, round(s.distrust_window_s / s.control_step_s))  # window_steps(s)
    d.newly = d.share > s.distrust_share and not d.distrusted
    d.distrusted = d.distrusted or d.newly
    if not d.distrusted:
        return PASS
    zone = x.zone_id
    return fallback(
        FallbackReason.POLICY_DISTRUSTED,
        f"the fallback served {d.share:.0%} of the last {s.distrust_window_s / 3600:g} h (more than "
        f"{s.distrust_share:.0%}): the zone stays on the fallback until an operator re-enables the policy "
        f"(POST /v1/zones/{zone}/policy-trust) or a new spec revision is activated",
    )


def sync_trust(d: DistrustState, version: int, distrusted: bool) -> bool:
    """Adopt the zone row's trust flag when its version moves (re-enable, new revision, another process);
    True when it re-enabled the policy here (the caller resets the hand-off latch)."""
    if d.version == version:
        return False
    d.version = version
    enabled = d.distrusted and not distrusted
    if enabled:
        d.history.clear()
        d.fallbacks = 0
    d.distrusted = distrusted
    return enabled
