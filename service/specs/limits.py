"""Hard physical limits of a spec: checked whatever ``allow_extrapolation`` says.

Extrapolation lets an operator leave the trained envelope a little; it must never let through a value no
data center has: a negative server count, a setpoint of -1e300, or a temperature typed in Fahrenheit.
Limits are by unit, falling back to ten envelope widths around the envelope for other units.
"""

from __future__ import annotations

from collections.abc import Mapping

from policy_artefact import Manifest
from service.errors import InvalidInputError
from service.units import unit_hint

TEMPERATURE_C = (10.0, 40.0)  # a zone or supply setpoint outside this is not a data-center setpoint
HUMIDITY_RH = (1.0, 99.0)
COUNT_FACTOR = 10.0  # a count (servers) may extrapolate up to this many times the envelope's top
WIDTHS = 10.0  # other units: this many envelope widths either side of the envelope


def hard_range(unit: str, low: float, high: float) -> tuple[float, float, bool]:
    """(lo, hi, lo_exclusive) for a variable with this unit and trained envelope [low, high]."""
    if unit == "C":
        return (*TEMPERATURE_C, False)
    if unit == "%RH":
        return (*HUMIDITY_RH, False)
    if unit in ("servers", "units", "count"):
        return 0.0, COUNT_FACTOR * high, True
    width = max(high - low, abs(high), 1e-9)
    return low - WIDTHS * width, high + WIDTHS * width, False


def check_hard_limits(manifest: Manifest, mu: Mapping[str, float], psi: Mapping[str, float]) -> None:
    """Raise :class:`InvalidInputError` naming the first value outside its hard physical range."""
    for section, variables, values in (("mu", manifest.mu, mu), ("psi", manifest.psi, psi)):
        for var in variables:
            name, unit = var.name, var.unit
            if name not in values:
                continue
            x = float(values[name])
            lo, hi, open_lo = hard_range(unit, var.low, var.high)
            if (lo < x if open_lo else lo <= x) and x <= hi:
                continue
            where = f"{section}.{name}"
            interval = f"{'(' if open_lo else '['}{lo:g}, {hi:g}] {unit}"
            hint = unit_hint(name, x, unit, *TEMPERATURE_C)
            raise InvalidInputError(
                f"{where}={x:g} {unit} is physically implausible: hard limit {interval}, which applies "
                f"even with allow_extrapolation{hint}",
                where,
            )
