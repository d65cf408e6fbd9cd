"""Consistency of readings with each other: a value plausible on its own can be impossible beside another.

A wet-bulb temperature never exceeds the dry-bulb, nor a dew point the wet-bulb. An outdoor reading sent in
Fahrenheit (37 F = 2.8 C) passes its own plausible range read as C, but sits above the dry-bulb sent in C:
these rules name both fields. A rule applies only where the family observes both readings; each is a
small typed unit in :data:`RULES`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

TOLERANCE_C = 0.5  # sensor noise between two psychrometric readings


def _f_to_c(x: float) -> float:
    return (x - 32.0) * 5.0 / 9.0


@dataclass(frozen=True)
class AtMost:
    """Reading ``lower`` may not exceed reading ``upper`` by more than ``tolerance`` (same unit, C)."""

    lower: str
    upper: str
    why: str
    tolerance: float = TOLERANCE_C

    def problem(self, usable: Mapping[str, float]) -> tuple[str, str, str] | None:
        lo, hi = usable.get(self.lower), usable.get(self.upper)
        if lo is None or hi is None or lo <= hi + self.tolerance:
            return None
        where_lo, where_hi = f"observation.{self.lower}", f"observation.{self.upper}"
        hint = ""
        if _f_to_c(lo) <= hi + self.tolerance:
            hint = (
                f"; {lo:g} looks like Fahrenheit ({lo:g} F = {_f_to_c(lo):.1f} C): declare it with "
                f'"units": {{"{self.lower}": "F"}}'
            )
        message = (
            f"{where_lo}={lo:g} is above {where_hi}={hi:g} ({self.why}): one of them is wrong or in "
            f"another unit{hint}"
        )
        return "out_of_range", where_lo, message


RULES: tuple[AtMost, ...] = (
    AtMost("outdoor_wet_bulb", "outdoor_dry_bulb", "a wet-bulb temperature is at most the dry-bulb"),
    AtMost("outdoor_dew_point", "outdoor_wet_bulb", "a dew point is at most the wet-bulb temperature"),
    AtMost("outdoor_dew_point", "outdoor_dry_bulb", "a dew point is at most the dry-bulb temperature"),
    AtMost("zone_dew_point", "zone_air_temperature", "a dew point is at most the air temperature"),
)


def problems(usable: Mapping[str, float]) -> list[tuple[str, str, str]]:
    """``(reason, field, message)`` of every rule the (individually plausible) readings break."""
    return [p for rule in RULES if (p := rule.problem(usable)) is not None]
