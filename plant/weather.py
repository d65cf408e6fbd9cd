"""Hourly weather from an EnergyPlus EPW file, with derived humidity ratio and wet-bulb temperature."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from plant import psychro

WEATHER_DIR = Path(__file__).parent / "weather"
DEFAULT_EPW = "USA_FL_Tampa.Intl.AP.722110_TMY3.epw"
HOURS_PER_YEAR = 8760


class WeatherError(ValueError):
    """A weather file that cannot be read or has implausible values."""


@dataclass(frozen=True)
class Weather:
    """One year of hourly outdoor conditions; index 0 is 00:00-01:00 on 1 January."""

    location: str
    dry_bulb: np.ndarray  # C
    dew_point: np.ndarray  # C
    relative_humidity: np.ndarray  # %
    pressure: np.ndarray  # Pa
    humidity_ratio: np.ndarray  # kg/kg
    wet_bulb: np.ndarray  # C

    def table(self) -> np.ndarray:
        """(8760, 4) float64 array [dry_bulb, humidity_ratio, pressure, wet_bulb] for the kernel."""
        return np.ascontiguousarray(
            np.stack([self.dry_bulb, self.humidity_ratio, self.pressure, self.wet_bulb], axis=1)
        )


def read_epw(path: str | Path) -> Weather:
    """Parse an EPW file (8 header lines, then 8760 hourly records) and derive psychrometric states."""
    path = Path(path)
    if not path.is_file():
        raise WeatherError(f"weather file {path} does not exist")
    with path.open(newline="", encoding="latin-1") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0][0] != "LOCATION":
        raise WeatherError(f"{path}: not an EPW file (first line must start with LOCATION)")
    location = ", ".join(rows[0][1:4])
    data = [r for r in rows[8:] if r]
    if len(data) < HOURS_PER_YEAR:
        raise WeatherError(f"{path}: {len(data)} hourly records, expected {HOURS_PER_YEAR}")
    data = data[:HOURS_PER_YEAR]
    try:
        arr = np.array([[float(r[6]), float(r[7]), float(r[8]), float(r[9])] for r in data])
    except (ValueError, IndexError) as exc:
        raise WeatherError(f"{path}: malformed record ({exc})") from None
    db, dp, rh, p = arr.T
    if not (np.all(np.abs(db) < 70) and np.all(dp <= db + 0.5) and np.all((p > 6e4) & (p < 1.1e5))):
        raise WeatherError(f"{path}: implausible dry-bulb, dew-point or pressure values")
    dp = np.minimum(dp, db)
    w = psychro.dew_point_humidity_ratio_array(dp, p)
    wb = psychro.wet_bulb_array(db, w, p)
    return Weather(location, db, dp, rh, p, w, wb)


@lru_cache(maxsize=8)
def load_weather(name: str = DEFAULT_EPW) -> Weather:
    """Load a shipped (or absolute-path) EPW file once per process."""
    path = Path(name)
    if not path.is_absolute():
        path = WEATHER_DIR / name
    return read_epw(path)
