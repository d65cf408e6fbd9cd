"""Guard 3, the SLA hand-off with hysteresis.

The zone goes from the policy to the fallback when it is outside its SLA band by more than
``handoff_enter_margin_c`` (or the humidity analogue) on ``handoff_enter_steps`` consecutive steps, or by
more than ``handoff_enter_now_margin_c`` on one (a single noisy or lagging reading past the margin is not
a hand-off: at the 27 C corner of ``z1-sensors``, 0.15 K noise on a zone the envelope held 0.1 C inside
its edge crossed the margin every few hours and each crossing cost 9-12 steps of fallback); it goes back
to the policy only after ``handoff_return_steps`` consecutive steps inside the band by at least
``handoff_return_margin_c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from service.actions.safety.step import PASS, StepInputs, Verdict, fallback
from service.actions.safety.vocabulary import Controller, FallbackReason
from service.settings import Settings

# enum members as module constants: a class attribute lookup of a member costs ~0.27 us (Python 3.11)
_POLICY, _FALLBACK = Controller.POLICY, Controller.FALLBACK


@dataclass
class HandoffState:
    """The hand-off latch and its two counters."""

    on_fallback: bool = False
    in_band_steps: int = 0  # consecutive steps inside the band with the return margin
    outside_steps: int = 0  # consecutive steps outside the band by more than the enter margin

    def report(self, s: Settings) -> dict[str, Any]:
        """The response's ``safety.handoff``."""
        return {
            "state": _FALLBACK if self.on_fallback else _POLICY,
            "in_band_steps": self.in_band_steps,
            "return_after_steps": s.handoff_return_steps,
        }


def handoff_guard(h: HandoffState, x: StepInputs, s: Settings) -> Verdict:
    """Move the latch on this step's readings, then, while it is on the fallback, ``sla_violation``
    (outside the band) or ``recovering`` (inside, the dwell before the policy returns).

    Enter past the margin outside the band on ``handoff_enter_steps`` consecutive steps (at once past the
    larger margin); return after the dwell inside the band with margin. Without any reading to judge by
    the latch holds (a missing reading is its own reason)."""
    t_v, h_v = x.t_v or 0.0, x.h_v or 0.0
    if x.temp is None and x.rh is None:
        pass
    elif t_v > s.handoff_enter_margin_c or h_v > s.handoff_enter_margin_rh:
        h.outside_steps += 1
        now = t_v > s.handoff_enter_now_margin_c or h_v > s.handoff_enter_now_margin_rh
        if now or h.on_fallback or h.outside_steps >= s.handoff_enter_steps:
            h.on_fallback, h.in_band_steps = True, 0
    else:
        h.outside_steps = 0
        if h.on_fallback:
            t_band, h_band, rh = x.t_band, x.h_band, x.rh
            inside = (t_band is None or t_band.inside_by(x.temp, s.handoff_return_margin_c)) and (
                h_band is None or rh is None or h_band.inside_by(rh, s.handoff_return_margin_rh)
            )
            h.in_band_steps = h.in_band_steps + 1 if inside else 0
            if h.in_band_steps >= s.handoff_return_steps:
                h.on_fallback, h.in_band_steps = False, 0
    if not h.on_fallback:
        return PASS
    if t_v > 0 or h_v > 0:
        return fallback(
            FallbackReason.SLA_VIOLATION,
            f"the zone is outside its SLA band (temperature {t_v:.2f} C, humidity {h_v:.2f} %RH); the fallback "
            f"serves until it has been {s.handoff_return_steps} steps inside the band by "
            f"{s.handoff_return_margin_c:g} C ({h.in_band_steps} so far)",
        )
    return fallback(
        FallbackReason.RECOVERING,
        f"back in band {h.in_band_steps}/{s.handoff_return_steps} steps; the policy returns after the dwell",
    )
