"""Reading a BMS trend log through a point map: columns -> named quantities in SI-ish plant units.

A trend log is a CSV (or Parquet, when pyarrow is installed) export with a timestamp column (ISO 8601 or
epoch seconds; naive ISO times are taken as UTC) and one column per point, 1- to 15-minute samples, gaps
allowed (empty cells, NaN, or missing rows). The point map (YAML) says, for each quantity, the column and
its unit::

    timestamp: {column: Time}
    points:
      zone_air_temperature: {column: ZN1-RAT, unit: F}
      supply_air_temperature: {column: CRAC1-SAT, unit: C}
      airflow: {column: CRAC1-FAN-SPD, unit: "%"}
      it_power: {column: UPS-OUT, unit: W}
      ...

Every refusal is a `TrendLogError` whose message starts with the point it is about.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from plant.psychro import STANDARD_AIR_DENSITY


class TrendLogError(ValueError):
    """A trend log or point map that cannot be used; `point` names the offending quantity."""

    def __init__(self, point: str, message: str) -> None:
        super().__init__(f"point {point}: {message}")
        self.point = point


# quantity -> (kind, required, plausible range in the converted unit)
TEMPERATURE, POWER, FRACTION, AIRFLOW = "temperature", "power", "fraction", "airflow"
UNITS = {
    TEMPERATURE: ("C", "F", "K"),
    POWER: ("W", "kW"),
    FRACTION: ("%", "fraction", "1"),
    AIRFLOW: ("%", "fraction", "1", "kg/s", "m3/s", "cfm"),
}


@dataclass(frozen=True)
class Quantity:
    name: str
    kind: str
    required: bool
    low: float
    high: float
    description: str


QUANTITIES: dict[str, Quantity] = {
    q.name: q
    for q in (
        Quantity("zone_air_temperature", TEMPERATURE, True, 10.0, 45.0, "zone (return) air temperature"),
        Quantity("supply_air_temperature", TEMPERATURE, True, 4.0, 40.0, "cooling-unit supply air"),
        Quantity(
            "rack_inlet_temperature", TEMPERATURE, False, 4.0, 45.0, "server inlet (contained aisle) air"
        ),
        Quantity("supply_air_temperature_setpoint", TEMPERATURE, False, 4.0, 40.0, "its setpoint"),
        Quantity("airflow", AIRFLOW, True, 0.0, 1.05, "fan speed / airflow (fraction of design or kg/s)"),
        Quantity("it_power", POWER, True, 0.5, 20000.0, "IT electrical power of the zone"),
        Quantity("workload_utilisation", FRACTION, False, 0.0, 1.0, "server utilisation"),
        Quantity("outdoor_dry_bulb", TEMPERATURE, True, -45.0, 55.0, "outdoor dry bulb"),
        Quantity("outdoor_wet_bulb", TEMPERATURE, False, -45.0, 40.0, "outdoor wet bulb"),
        Quantity("outdoor_relative_humidity", FRACTION, False, 0.0, 1.0, "outdoor RH (if no wet bulb)"),
        Quantity("crac_fan_power", POWER, False, 0.0, 2000.0, "cooling-unit fan electrical power"),
        Quantity("hvac_power", POWER, False, 0.0, 20000.0, "total HVAC electrical power"),
    )
}


@dataclass
class TrendLog:
    """Converted series on the log's own time grid (NaN where a sample is missing)."""

    time: np.ndarray  # epoch seconds, sorted, unique
    values: dict[str, np.ndarray]
    units: dict[str, str]  # the declared unit per point (after conversion every point is in plant units)
    airflow_absolute: bool  # airflow in kg/s rather than a fraction of design
    source: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.time)))

    def has(self, name: str) -> bool:
        return name in self.values


def _read_table(path: Path) -> dict[str, list[Any]]:
    if not path.is_file():
        raise TrendLogError("trend-log", f"file {path} does not exist")
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise TrendLogError(
                "trend-log", f"{path} is Parquet but pyarrow is not installed (pip install pyarrow)"
            ) from None
        return pq.read_table(path).to_pydict()
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise TrendLogError("trend-log", f"{path} is empty") from None
        cols: dict[str, list[Any]] = {h.strip(): [] for h in header}
        names = list(cols)
        for row in reader:
            for name, cell in zip(names, row, strict=False):
                cols[name].append(cell)
            for name in names[len(row) :]:
                cols[name].append("")
    return cols


def _timestamp(value: Any) -> float:
    if isinstance(value, datetime):
        return (value if value.tzinfo else value.replace(tzinfo=UTC)).timestamp()
    if isinstance(value, int | float):
        return float(value)
    s = str(value).strip()
    try:
        return float(s)
    except ValueError:
        pass
    dt = datetime.fromisoformat(s.replace("Z", "+00:00"))
    return (dt if dt.tzinfo else dt.replace(tzinfo=UTC)).timestamp()


def _number(cell: Any) -> float:
    if cell is None:
        return math.nan
    if isinstance(cell, int | float):
        return float(cell)
    s = str(cell).strip()
    if s == "" or s.lower() in ("nan", "null", "none", "na", "n/a"):
        return math.nan
    return float(s)


def _convert(q: Quantity, unit: str, x: np.ndarray) -> np.ndarray:
    if q.kind == TEMPERATURE:
        return {"C": x, "F": (x - 32.0) * 5.0 / 9.0, "K": x - 273.15}[unit]
    if q.kind == POWER:
        return x / 1000.0 if unit == "W" else x
    if unit == "%":
        return x / 100.0
    if unit == "m3/s":
        return x * STANDARD_AIR_DENSITY
    if unit == "cfm":
        return x * 0.000471947 * STANDARD_AIR_DENSITY
    return x


def _unit_hint(q: Quantity, unit: str, raw: np.ndarray) -> str:
    """A guess at the unit the values are really in, for the wrong-unit message ('' if none fits)."""
    med = float(np.nanmedian(raw))
    for other in UNITS[q.kind]:
        if other == unit or (
            q.kind == AIRFLOW and (other in ("kg/s", "m3/s", "cfm")) != (unit in ("kg/s", "m3/s", "cfm"))
        ):
            continue
        y = float(np.nanmedian(_convert(q, other, np.array([med]))))
        if q.low <= y <= q.high:
            return other
    return ""


def load_point_map(path: str | Path) -> dict[str, Any]:
    """Parse POINTS.yaml: {timestamp: {column}, points: {quantity: {column, unit}}}."""
    p = Path(path)
    if not p.is_file():
        raise TrendLogError("points", f"point map {p} does not exist")
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise TrendLogError("points", f"{p}: invalid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("points"), dict):
        raise TrendLogError(
            "points", f"{p}: expected a mapping with 'points: {{quantity: {{column, unit}}}}'"
        )
    unknown = sorted(set(doc["points"]) - set(QUANTITIES))
    if unknown:
        raise TrendLogError(unknown[0], f"unknown quantity in {p}; known quantities {sorted(QUANTITIES)}")
    for name, spec in doc["points"].items():
        q = QUANTITIES[name]
        if not isinstance(spec, dict) or "column" not in spec or "unit" not in spec:
            raise TrendLogError(name, f"expected {{column, unit}} in {p}, got {spec!r}")
        if str(spec["unit"]) not in UNITS[q.kind]:
            raise TrendLogError(
                name, f"unit {spec['unit']!r} is not one of {list(UNITS[q.kind])} for a {q.kind}"
            )
    return doc


def read_trend_log(path: str | Path, point_map: Mapping[str, Any]) -> TrendLog:
    """Read, convert and check the points; refuse (TrendLogError naming the point) on bad data."""
    table = _read_table(Path(path))
    ts_col = str((point_map.get("timestamp") or {}).get("column", "timestamp"))
    if ts_col not in table:
        raise TrendLogError("timestamp", f"column {ts_col!r} not in the trend log (columns {sorted(table)})")
    raw_t = table[ts_col]
    try:
        t = np.array([_timestamp(v) for v in raw_t], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TrendLogError(
            "timestamp", f"column {ts_col!r}: not ISO 8601 or epoch seconds ({exc})"
        ) from None
    points = point_map["points"]
    missing = [n for n, q in QUANTITIES.items() if q.required and n not in points]
    if missing:
        raise TrendLogError(missing[0], f"missing from the point map: {QUANTITIES[missing[0]].description}")
    if "outdoor_wet_bulb" not in points and "outdoor_relative_humidity" not in points:
        raise TrendLogError(
            "outdoor_wet_bulb", "missing from the point map (give it or outdoor_relative_humidity)"
        )
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    values: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for name, spec in points.items():
        q = QUANTITIES[name]
        col, unit = str(spec["column"]), str(spec["unit"])
        if col not in table:
            raise TrendLogError(name, f"column {col!r} not in the trend log (columns {sorted(table)})")
        try:
            raw = np.array([_number(c) for c in table[col]], dtype=np.float64)[order][keep]
        except (TypeError, ValueError) as exc:
            raise TrendLogError(name, f"column {col!r} has a non-numeric value ({exc})") from None
        if np.all(np.isnan(raw)):
            raise TrendLogError(name, f"column {col!r} has no values")
        x = _convert(q, unit, raw)
        lo, hi = (0.0, 1000.0) if (q.kind == AIRFLOW and unit in ("kg/s", "m3/s", "cfm")) else (q.low, q.high)
        finite = x[np.isfinite(x)]
        inside = (finite >= lo) & (finite <= hi)
        if inside.mean() < 0.5:
            hint = _unit_hint(q, unit, raw)
            why = f"; the values look like {hint}" if hint else ""
            raise TrendLogError(
                name,
                f"column {col!r} declared in {unit}: median {np.nanmedian(raw):.4g} is implausible for "
                f"{q.description} (expected {lo:g}..{hi:g} after conversion){why} - wrong unit?",
            )
        if not inside.all():
            bad = finite[~inside]
            raise TrendLogError(
                name,
                f"column {col!r}: {bad.size} implausible value(s), e.g. {bad[0]:.4g} after conversion "
                f"(expected {lo:g}..{hi:g}); remove or blank them",
            )
        values[name], units[name] = x, unit
    t = t[keep]
    if t.size < 3:
        raise TrendLogError("timestamp", f"only {t.size} samples")
    period = float(np.median(np.diff(t)))
    if not 55.0 <= period <= 960.0:
        raise TrendLogError("timestamp", f"median sample period {period:g} s is outside 1..15 minutes")
    flow_abs = str(points["airflow"]["unit"]) in ("kg/s", "m3/s", "cfm")
    return TrendLog(time=t, values=values, units=units, airflow_absolute=flow_abs, source=str(path))
