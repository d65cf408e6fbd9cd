"""What a BMS does not have to send: units converted, time of day and the workload forecast filled in.

- **Units**: `units: {name: unit}` on the request converts those readings into the family's units
  (`service.units`: F -> C, W -> kW, ...).
- **Time of day**: `time_of_day_sin/cos` are `sin/cos(2 pi h / 24)` of the step's local hour `h` in the zone's
  IANA time zone (zone setting `time_zone`, default UTC), derived from the request's `timestamp`. A value the
  client sends wins (sent as is; the response's `derived` lists only what the service filled in).
- **Workload forecast**: an absent `workload_next` defaults to the reading of `workload_utilisation`
  (persistence: the next 15 minutes look like the current ones), as a BMS has no scheduler forecast.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import UTC, datetime
from functools import lru_cache
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from policy_artefact import Artefact
from service.errors import InvalidInputError
from service.units import convert

TIME_OF_DAY = ("time_of_day_sin", "time_of_day_cos")
FORECAST, FORECAST_DEFAULT_FROM = "workload_next", "workload_utilisation"


@lru_cache(maxsize=512)
def time_zone(name: str) -> ZoneInfo:
    """The IANA time zone `name` (cached); an unknown name is an error that gives examples."""
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        raise InvalidInputError(
            f"time_zone: {name!r} is not an IANA time zone name (e.g. 'UTC', 'Europe/Berlin', "
            "'America/New_York', 'Asia/Singapore')",
            "time_zone",
        ) from None


def local_hour(timestamp: float, zone: str) -> float:
    """The hour of the day (0 <= h < 24, fractional) of epoch `timestamp` in the IANA time zone `zone`."""
    t = datetime.fromtimestamp(timestamp, UTC).astimezone(time_zone(zone))
    return t.hour + t.minute / 60.0 + (t.second + t.microsecond / 1e6) / 3600.0


def time_of_day(timestamp: float, zone: str) -> dict[str, float]:
    """The family observations `time_of_day_sin/cos` at `timestamp`, local time of `zone`."""
    angle = 2.0 * math.pi * local_hour(timestamp, zone) / 24.0
    return {"time_of_day_sin": math.sin(angle), "time_of_day_cos": math.cos(angle)}


_FAMILY: dict[int, tuple[Artefact, dict[str, str], frozenset[str]]] = {}


def _family(art: Artefact) -> tuple[dict[str, str], frozenset[str]]:
    """(observation name -> unit, the observation names) of an artefact, built once per artefact (the
    entry holds the artefact, so its id is not reused while the entry lives)."""
    hit = _FAMILY.get(id(art))
    if hit is None or hit[0] is not art:
        units = {v["name"]: v["unit"] for v in art.manifest["observations"]}
        hit = _FAMILY[id(art)] = (art, units, frozenset(art.obs_names))
    return hit[1], hit[2]


def complete(
    art: Artefact,
    observation: Mapping[str, float | None],
    units: Mapping[str, str] | None,
    timestamp: float,
    zone_tz: str,
) -> tuple[dict[str, float | None], dict[str, float]]:
    """(the observation in family units with the derivable values filled in, what was filled in)."""
    family_units, names = _family(art)
    obs = convert(observation, units, family_units, "observation")
    derived: dict[str, float] = {}
    if any(n in names and n not in obs for n in TIME_OF_DAY):
        for name, value in time_of_day(timestamp, zone_tz).items():
            if name in names and name not in obs:
                derived[name] = value
    if FORECAST in names and FORECAST not in obs and obs.get(FORECAST_DEFAULT_FROM) is not None:
        derived[FORECAST] = float(obs[FORECAST_DEFAULT_FROM])  # type: ignore[arg-type]
    obs.update(derived)
    return obs, derived
