"""The fallback law's supply-setpoint loop as a transfer function, for loop-margin analysis.

:func:`policy_artefact.fallback_law.fallback_step` moves the supply setpoint by
``-(gain * e + damping * (e - e_prev))`` per step: a velocity-form PI on the zone error ``e``. On the
z-transform (z^-1 = one control step) that is ``u(z) = -C(z) e(z)`` with
``C(z) = (gain + damping (1 - z^-1)) / (1 - z^-1)``; ``python -m plant safety-eval --margins`` closes it
around a plant's measured step response. The rate limits, tracking window and feedforward are left out
(the small-signal loop).
"""

from __future__ import annotations

import numpy as np

from policy_artefact.fallback_law import FallbackTuning


def supply_transfer(z: np.ndarray, tuning: FallbackTuning | None = None) -> np.ndarray:
    """C(z) of the law's supply-setpoint PI at the complex points ``z`` (C of setpoint per C of zone
    error, sign left out: the law cools a zone above its target)."""
    t = tuning or FallbackTuning()
    back = 1 - 1 / np.asarray(z)
    return np.asarray((t.gain + t.damping * back) / back)
