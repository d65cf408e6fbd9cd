"""The envelope's second lever, for a coil that cannot reach its supply setpoint (a chilled-water setpoint
too warm for it, a weak coil) while the zone is past the hot margin: a colder supply setpoint cools
nothing there, so the coil's water setpoint (the ``coil_water_setpoint`` role: the chilled water; in a
layout without it, every other actuator) steps towards its safe side from its last value at the fallback
law's ramp (``FallbackTuning.ramp_fraction`` of its range per step), as the law would move it, or further
where the policy asks. Once it has, it holds (no move away from the safe side) until the zone is back at
its band centre (:mod:`.envelope` keeps that latch). The tower fan is left to the policy: it sets the
condenser water, which changes the chiller's power, not the water the coil gets (the chiller holds its
setpoint)."""

from __future__ import annotations

from collections.abc import Sequence

from policy_artefact.fallback_law import ActionLayout


def coil_water(
    out: list[float],
    refs: list[list[float]],
    lay: ActionLayout,
    stepping: bool,
    ramp_fraction: float,
    low: Sequence[float],
    high: Sequence[float],
) -> None:
    """Move the coil's water setpoint(s) in ``out`` towards the safe side: held no further from it than
    the last value, and, ``stepping`` (short coil past the hot margin), one ramp step closer counted from
    each of ``refs`` (the reading may not show the last step yet): the smallest move holds."""
    cons, last = lay.conservative.tolist(), refs[0]
    for j in lay.others if lay.coil_water is None else (lay.coil_water,):
        toward = last[j]
        if stepping:
            step = ramp_fraction * (high[j] - low[j])
            moves = [ref[j] + min(max(cons[j] - ref[j], -step), step) for ref in refs]
            least = max(moves, key=lambda v: abs(cons[j] - v))
            if abs(cons[j] - least) < abs(cons[j] - toward):
                toward = least
        if abs(cons[j] - toward) < abs(cons[j] - out[j]):
            out[j] = toward
