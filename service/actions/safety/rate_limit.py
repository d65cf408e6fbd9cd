"""Guard 7, clamp and rate limit: every step's setpoints are clamped to the actuator bounds; the policy's
are also limited to ``rate_limit_fraction`` of each actuator's range per step, counted from where the step
started (the layer's last setpoints, else what the plant runs now)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from policy_artefact.fallback_law import clip_float
from service.actions.safety.step import Override, StepInputs, Verdict, override
from service.actions.safety.vocabulary import OverrideKind
from service.settings import Settings

# enum members as module constants: a class attribute lookup of a member costs ~0.27 us (Python 3.11)
_CLAMP, _RATE_LIMIT = OverrideKind.CLAMP, OverrideKind.RATE_LIMIT


def rate_limit_guard(_: None, x: StepInputs, s: Settings) -> Verdict:
    """Clamp (a fallback step), or clamp and rate limit from ``x.start`` (a policy step)."""
    assert x.setpoints is not None
    c = x.consts
    if x.reasons:
        previous, max_step = None, None
    else:
        previous = x.start
        max_step = [s.rate_limit_fraction * (h - lo) for lo, h in zip(c.act_low, c.act_high, strict=True)]
    out, ovs = clamp_limit(c.action_names, c.act_low, c.act_high, x.setpoints, previous, max_step)
    return Verdict(setpoints=out, overrides=ovs)


def clamp_and_limit(
    art: Any,
    requested: np.ndarray | list[float],
    previous: np.ndarray | None,
    max_step: np.ndarray | list[float] | None,
) -> tuple[np.ndarray, list[Override]]:
    """Clamp to the bounds of ``art`` (``act_low``, ``act_high``, ``action_names``: an artefact or
    anything shaped like one), then limit the change from ``previous`` to ``max_step`` per action."""
    names = tuple(art.action_names)
    return clamp_limit(names, art.act_low.tolist(), art.act_high.tolist(), requested, previous, max_step)


def clamp_limit(
    names: tuple[str, ...],
    low: Sequence[float],
    high: Sequence[float],
    requested: np.ndarray | list[float],
    previous: np.ndarray | None,
    max_step: np.ndarray | list[float] | None,
) -> tuple[np.ndarray, list[Override]]:
    """Clamp to [low, high], then limit the change from ``previous`` to ``max_step`` per action (in
    Python floats, with numpy's clip semantics: NaN propagates)."""
    overrides: list[Override] = []
    req = requested.tolist() if isinstance(requested, np.ndarray) else list(requested)
    out = [clip_float(v, lo, hi) for v, lo, hi in zip(req, low, high, strict=True)]
    for i, (r, o) in enumerate(zip(req, out, strict=True)):
        if o != r:
            overrides.append(override(names, i, _CLAMP, r, o))
    if previous is not None and max_step is not None:
        steps = max_step.tolist() if isinstance(max_step, np.ndarray) else max_step
        limited = [clip_float(o, p - m, p + m) for o, p, m in zip(out, previous.tolist(), steps, strict=True)]
        for i, (o, v) in enumerate(zip(out, limited, strict=True)):
            if abs(v - o) > 1e-9:
                overrides.append(override(names, i, _RATE_LIMIT, o, v))
        out = limited
    return np.array(out, dtype=np.float64), overrides
