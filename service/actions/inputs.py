"""What a BMS does not have to send: units converted, time of day and the workload forecast filled in.

- **Units**: `units: {name: unit}` on the request converts those readings into the family's units
  (`service.units`: F -> C, W -> kW, ...).
- **Time of day**: `time_of_day_sin/cos` are `sin/cos(2 pi h / 24)` of the step's local hour `h` in the zone's
  IANA time zone (zone setting `time_zone`, default UTC), derived from the request's `timestamp`. A value the
  client sends wins (sent as is; the response's `derived` lists only what the service filled in).
- **Workload forecast**: an absent `workload_next` defaults to the reading of `workload_utilisation`
  (persistence: the next 15 minutes look like the current ones), as a BMS has no scheduler forecast.
- **Previous actions** (observations with ``previous_action`` in the manifest,
  :mod:`policy_artefact.previous_action`): a value the client sends wins (a BMS reading back its active
  setpoint; converted and range-checked like any reading); absent or null, the setpoints the service last
  served the zone (policy or fallback) when they are recent by the safety layer's rule
  (:meth:`SafetyLayer.recent_setpoints`), else `initial_previous_action` (supply-air setpoint = the
  supply-air reading, other actions mid-range).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import lru_cache
from typing import Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from policy_artefact import Artefact
from policy_artefact.previous_action import initial_previous_action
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


@dataclass(frozen=True)
class _Family:
    """What :func:`complete` needs of an artefact, built once per artefact."""

    units: dict[str, str]  # observation name -> unit
    names: frozenset[str]  # the observation names
    previous: tuple[tuple[str, str, int], ...]  # (observation, action, action index) of previous actions
    actions: Sequence[Mapping[str, Any]]  # the manifest's action entries (the initial rule's input)


_FAMILY: dict[int, tuple[Artefact, _Family]] = {}


def _family(art: Artefact) -> _Family:
    """The artefact's :class:`_Family` (the entry holds the artefact, so its id is not reused while the
    entry lives)."""
    hit = _FAMILY.get(id(art))
    if hit is None or hit[0] is not art:
        m = art.manifest
        index = {name: i for i, name in enumerate(art.action_names)}
        previous = tuple((o, a, index[a]) for o, a in art.previous_actions.items())
        fam = _Family(
            {v.name: v.unit for v in m.observations},
            frozenset(art.obs_names),
            previous,
            [a.as_json() for a in m.actions],
        )
        hit = _FAMILY[id(art)] = (art, fam)
    return hit[1]


def optional_observations(art: Artefact) -> frozenset[str]:
    """The artefact's observations a client may leave out (the service fills them in)."""
    names = _family(art).names
    return frozenset(
        n for n in (*TIME_OF_DAY, FORECAST, *art.previous_actions, *art.plant_context) if n in names
    )


def readback(
    art: Artefact, observation: Mapping[str, float | None], usable: Mapping[str, float]
) -> dict[int, float]:
    """action index -> the active setpoint the client read back itself (a previous-action observation it
    sent, usable after the checks; the ones this module filled in are not read-backs): what the plant runs,
    which the safety layer starts from on a step without a recent setpoint of its own."""
    return {
        i: usable[o] for o, _, i in _family(art).previous if observation.get(o) is not None and o in usable
    }


def complete(
    art: Artefact,
    observation: Mapping[str, float | None],
    units: Mapping[str, str] | None,
    timestamp: float,
    zone_tz: str,
    last_served: np.ndarray | None = None,
    plant_context: Mapping[str, float] | None = None,
    measured_only: frozenset[str] = frozenset(),
) -> tuple[dict[str, float | None], dict[str, float]]:
    """(the observation in family units with the derivable values filled in, what was filled in).

    ``last_served``: the setpoints the service last served the zone, in manifest action order, when they
    are recent (None: no recent step); used for the previous-action observations the client left out,
    except those in ``measured_only`` (a supervisory zone's airflow, which only the BMS can read back: a
    null stays a missing reading).
    ``plant_context``: the zone's resolved plant-context inputs (service.policies.plant_context), used for
    those the client left out.
    """
    fam = _family(art)
    names = fam.names
    obs = convert(observation, units, fam.units, "observation")
    derived: dict[str, float] = {}
    if any(n in names and n not in obs for n in TIME_OF_DAY):
        for name, value in time_of_day(timestamp, zone_tz).items():
            if name in names and name not in obs:
                derived[name] = value
    if FORECAST in names and FORECAST not in obs and obs.get(FORECAST_DEFAULT_FROM) is not None:
        derived[FORECAST] = float(obs[FORECAST_DEFAULT_FROM])  # type: ignore[arg-type]
    if fam.previous:
        _previous(fam, obs, last_served, derived, measured_only)
    for name, value in (plant_context or {}).items():
        if obs.get(name) is None:
            derived[name] = value
    obs.update(derived)
    return obs, derived


def _previous(
    fam: _Family,
    obs: Mapping[str, float | None],
    last_served: np.ndarray | None,
    derived: dict[str, float],
    measured_only: frozenset[str],
) -> None:
    """Fill the previous-action observations the client did not send (or sent as null) into ``derived``,
    but not those in ``measured_only``."""
    todo = [p for p in fam.previous if obs.get(p[0]) is None and p[0] not in measured_only]
    if not todo:
        return
    if last_served is not None:
        served = last_served.tolist()
        for name, _, i in todo:
            derived[name] = float(served[i])
        return
    readings = {k: v for k, v in obs.items() if v is not None and math.isfinite(v)}
    initial = initial_previous_action(fam.actions, readings)
    for name, action, _ in todo:
        derived[name] = initial[action]
