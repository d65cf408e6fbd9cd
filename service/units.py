"""Units as a BMS writes them: common spellings, conversion to the family's unit, and Fahrenheit hints.

The families' units are `C`, `%RH`, `kW`, `1` (a fraction), `servers`, `L`, `L/kWh`. A request may declare
the unit of any value (`units: {name: unit}`); accepted spellings are folded to the canonical unit and the
value is converted when the unit differs (`F` -> `C`, `W`/`MW` -> `kW`, `%` -> fraction). A temperature
that is implausible in C but plausible in F gets a message that says so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from service.errors import InvalidInputError

# family unit -> the BACnet engineering unit the point list suggests (GET /v1/families/{f}/points)
BACNET_UNITS = {"C": "degrees-celsius", "kW": "kilowatts", "%RH": "percent-relative-humidity", "L": "liters"}
NO_UNITS = "no-units"  # BACnet's name for a value with no unit: the family's own unit, whatever it is


def bacnet_units(unit: str) -> str:
    """The BACnet engineering unit suggested for a family unit (``no-units`` where BACnet has none)."""
    return BACNET_UNITS.get(unit, NO_UNITS)


# spelling (lower-case; spaces, '-' and '_' removed) -> canonical unit
_SPELLINGS: dict[str, str] = {
    **dict.fromkeys(("c", "°c", "degc", "celsius", "degreescelsius", "ºc", "℃"), "C"),
    **dict.fromkeys(("f", "°f", "degf", "fahrenheit", "degreesfahrenheit", "ºf", "℉"), "F"),
    **dict.fromkeys(("k", "kelvin", "degreeskelvin"), "K"),
    **dict.fromkeys(("kw", "kilowatt", "kilowatts"), "kW"),
    **dict.fromkeys(("w", "watt", "watts"), "W"),
    **dict.fromkeys(("mw", "megawatt", "megawatts"), "MW"),
    **dict.fromkeys(("%rh", "rh", "%", "percent", "pct", "percentrelativehumidity"), "%"),
    **dict.fromkeys(("1", "fraction", "ratio", ""), "1"),
    **dict.fromkeys(("l", "litre", "litres", "liter", "liters"), "L"),
    **dict.fromkeys(("servers", "server", "units"), "servers"),
    **dict.fromkeys(("l/kwh",), "L/kWh"),
    "nounits": NO_UNITS,
}
# (declared canonical unit, family unit) -> conversion into the family unit
_CONVERT: dict[tuple[str, str], Callable[[float], float]] = {
    ("F", "C"): lambda x: (x - 32.0) * 5.0 / 9.0,
    ("K", "C"): lambda x: x - 273.15,
    ("W", "kW"): lambda x: x / 1000.0,
    ("MW", "kW"): lambda x: x * 1000.0,
    ("%", "%RH"): lambda x: x,
    ("%", "1"): lambda x: x / 100.0,
}


def canonical(unit: str) -> str | None:
    """The canonical unit of a spelling (`degC` -> `C`), or None when it is not known."""
    return _SPELLINGS.get(unit.strip().lower().replace(" ", "").replace("-", "").replace("_", ""))


def _family_canonical(unit: str) -> str:
    return "%" if unit == "%RH" else (canonical(unit) or unit)


def converter(name: str, declared: str, family_unit: str, where: str) -> Callable[[float], float]:
    """How to turn a value sent in `declared` into the family's `family_unit`; refuses other units."""
    have, want = canonical(declared), _family_canonical(family_unit)
    same = declared.strip() == family_unit or (have == NO_UNITS and bacnet_units(family_unit) == NO_UNITS)
    if same or (have is not None and (have == want or (have == "%" and family_unit == "%RH"))):
        return lambda x: x
    fn = _CONVERT.get((have, family_unit)) if have is not None else None
    if fn is None:
        accepted = sorted(
            {k for k, v in _SPELLINGS.items() if v == want and k} | {family_unit, bacnet_units(family_unit)}
        )
        convertible = sorted(a for a, b in _CONVERT if b == family_unit)
        also = f", or convertible: {convertible}" if convertible else ""
        raise InvalidInputError(
            f"{where}: unit {declared!r} of {name!r} is not accepted; {name} is in {family_unit} "
            f"(accepted spellings: {accepted}{also})",
            where,
        )
    return fn


def convert(
    values: Mapping[str, float | None],
    units: Mapping[str, str] | None,
    family_units: Mapping[str, str],
    section: str,
) -> dict[str, float | None]:
    """`values` in the family's units: each name with a declared unit in `units` is converted.

    `section` prefixes the error field (`observation`, `psi`, ...); a unit for a name that is not in
    `family_units` is refused, naming the known names.
    """
    out = dict(values)
    for name, unit in (units or {}).items():
        if name not in family_units:
            raise InvalidInputError(
                f"units: unknown name {name!r}; known names {sorted(family_units)}", f"units.{name}"
            )
        fn = converter(name, unit, family_units[name], f"units.{name}")
        x = out.get(name)
        if x is not None:
            out[name] = fn(x)
    return out


def unit_hint(name: str, value: float, unit: str, low: float, high: float) -> str:
    """For a value out of [low, high] in its family unit: a sentence saying it looks like another common
    unit (a temperature in Fahrenheit, a power in W) and how to declare it, when the converted reading would
    be plausible; else ''."""
    if low <= value <= high:
        return ""
    if unit == "1" and 1.0 < value <= 100.0 and low <= value / 100.0 <= high:
        return (
            f"; {value:g} looks like a percentage; send {value / 100.0:g}, or declare the unit with "
            f'"units": {{"{name}": "%"}} and the service converts it'
        )
    for family_unit, other, fn in (("C", "F", _CONVERT[("F", "C")]), ("kW", "W", _CONVERT[("W", "kW")])):
        if unit != family_unit:
            continue
        converted = fn(value)
        if low <= converted <= high:
            word = "Fahrenheit" if other == "F" else "watts"
            return (
                f"; {value:g} looks like {word} ({value:g} {other} = {converted:.1f} {unit}): send {unit}, or "
                f'declare the unit with "units": {{"{name}": "{other}"}} and the service converts it'
            )
    return ""
