"""Idempotent control steps: a repeated (zone, timestamp) step gets its first answer back.

A BMS gateway that times out retries the same step. Served again, the retry would be a new control step:
the safety layer's state would advance (rate limits move the setpoints on, the hand-off counts one reading
past the band twice), the KPI would count it twice. So :class:`StepReplay` keeps the answers of each
zone's last :data:`REPLAY_STEPS` steps (bounded memory per zone) and :meth:`ActionService.act` returns
the stored answer, marked ``replayed: true``, without calling the safety layer or recording anything.

The same (zone, timestamp) with a *different* request (another reading, unit, meter or ``on_invalid``)
is not a retry but a second step claiming the same time: a 409 that names the first field that differs,
so a gateway bug (two writers, a clock that does not advance) is seen instead of served stale setpoints.

Across replicas the memory is per process: a retry that reaches another replica is served there, and the
database keeps the first record of the step (the unique (zone_id, t) of ``action_steps``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from service.actions.schemas import ActionRequest
from service.errors import ConflictError

REPLAY_STEPS = 4  # answered steps kept per zone: a gateway retries within seconds, the next step is 15 min on


def _same(a: Any, b: Any) -> bool:
    """Equal, NaN equal to NaN (a retry of a step with a non-finite reading is still the same step)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def _mapping_diff(name: str, a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> str | None:
    a, b = a or {}, b or {}
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b or not _same(a[key], b[key]):
            return f"{name}.{key}"
    return None


def first_difference(first: ActionRequest, again: ActionRequest) -> tuple[str, Any, Any] | None:
    """(field, first value, this value) of the first difference between two requests of one step."""
    for name in ("observation", "units"):
        field = _mapping_diff(name, getattr(first, name), getattr(again, name))
        if field is not None:
            key = field.split(".", 1)[1]
            return field, (getattr(first, name) or {}).get(key), (getattr(again, name) or {}).get(key)
    m1 = first.meters.model_dump(exclude_none=True) if first.meters else None
    m2 = again.meters.model_dump(exclude_none=True) if again.meters else None
    field = _mapping_diff("meters", m1, m2)
    if field is not None:
        key = field.split(".", 1)[1]
        return field, (m1 or {}).get(key), (m2 or {}).get(key)
    if first.on_invalid != again.on_invalid:
        return "on_invalid", first.on_invalid, again.on_invalid
    return None


class StepReplay:
    """The answers of each zone's last :data:`REPLAY_STEPS` steps, by step timestamp."""

    def __init__(self, per_zone: int = REPLAY_STEPS) -> None:
        self._per_zone = per_zone
        self._zones: dict[str, dict[float, tuple[ActionRequest, dict[str, Any]]]] = {}

    def lookup(self, zone_id: str, req: ActionRequest) -> dict[str, Any] | ConflictError | None:
        """The stored first answer when this (zone, timestamp) was served with the same request (marked
        ``replayed``); the :class:`ConflictError` naming the first differing field when it was served with
        another request (the caller raises it once the request passed its own checks: an invalid reading
        is the clearer error); None for a new step."""
        seen = self._zones.get(zone_id)
        hit = seen.get(req.timestamp) if seen is not None else None
        if hit is None:
            return None
        first, out = hit
        diff = first_difference(first, req)
        if diff is None:
            return {**out, "replayed": True}
        field, was, now = diff
        return ConflictError(
            f"zone {zone_id!r} was already served the step at timestamp {req.timestamp:.3f} with "
            f"{field}={was!r}; this request has {now!r}. A retry must repeat the step unchanged (it gets the "
            "first answer back); a new step needs a new timestamp",
            field,
        )

    def remember(self, zone_id: str, req: ActionRequest, out: dict[str, Any]) -> None:
        seen = self._zones.get(zone_id)
        if seen is None:
            seen = self._zones[zone_id] = {}
        seen[req.timestamp] = (req, out)
        if len(seen) > self._per_zone:
            del seen[next(iter(seen))]  # the oldest answered step (insertion order)

    def forget(self, zone_id: str) -> None:
        """Drop a zone's answers (archived)."""
        self._zones.pop(zone_id, None)
