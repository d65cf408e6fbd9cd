"""numpy's float semantics on Python floats, for the fallback law's one-zone path
(:func:`policy_artefact.fallback_law.fallback_step` on scalars): NaN-propagating maximum / minimum / clip
and IEEE division, so the Python-float arithmetic rounds to the same doubles as the numpy arithmetic."""

from __future__ import annotations

from typing import Any

import numpy as np

NAN = float("nan")
INF = float("inf")


def as_float(v: Any) -> float:
    return NAN if v is None else float(v)  # np.asarray(None, dtype=float64) is NaN too


def np_max(a: float, b: float) -> float:
    """``np.maximum``: NaN propagates, ties keep ``a``."""
    return a if a >= b or a != a else b


def np_min(a: float, b: float) -> float:
    """``np.minimum``: NaN propagates, ties keep ``a``."""
    return a if a <= b or a != a else b


def clip_float(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one Python float (NaN propagates): ``min(max(x, lo), hi)`` as numpy rounds it."""
    return np_min(np_max(x, lo), hi)


def finite(v: float) -> bool:
    return v - v == 0.0  # finite: inf - inf and nan - nan are nan


def ieee_div(a: float, b: float) -> float:
    """IEEE division (numpy's result where Python raises)."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return NAN
    return INF if (a > 0) == (np.copysign(1.0, b) > 0) else -INF


def towards(x: float, goal: float, step: float) -> float:
    return x + clip_float(goal - x, -step, step)
