"""Guards 5 and 6: who acts. A zone without an active spec has no policy (``no_policy``); then the
fallback law (:mod:`policy_artefact.fallback_law`, the same code the emulator runs) acts on a step any
guard gave a reason for, starting from the setpoints last applied (bumpless), else the policy does."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policy_artefact.fallback_law import FallbackState, LawInputs, fallback_step
from service.actions.safety.step import PASS, StepInputs, Verdict, fallback
from service.actions.safety.vocabulary import FallbackReason
from service.settings import Settings


@dataclass
class LawState:
    """The fallback law's state while it is in charge (None while the policy is)."""

    law: FallbackState | None = None


def no_policy_guard(_: None, x: StepInputs, s: Settings) -> Verdict:
    if x.has_policy:
        return PASS
    zone = x.zone_id
    return fallback(
        FallbackReason.NO_POLICY, f"zone {zone!r} has no active spec; post one to /v1/zones/{zone}/specs"
    )


def controller_guard(st: LawState, x: StepInputs, s: Settings) -> Verdict:
    """The fallback law's setpoints on a step with a reason, else the policy's (``x.policy()``)."""
    assert x.start is not None
    if not x.reasons:
        st.law = None
        assert x.policy is not None, "a step without a reason needs the policy"
        return Verdict(setpoints=x.policy())
    c = x.consts
    if st.law is None:
        st.law = FallbackState(x.start.copy())
    inputs = LawInputs.from_readings(x.check.usable, x.psi, c.obs_set, c.roles)
    out, st.law = fallback_step(inputs, st.law, c.layout, s.fallback_tuning)
    return Verdict(setpoints=np.asarray(out, dtype=np.float64))
