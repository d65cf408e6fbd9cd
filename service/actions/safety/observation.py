"""Guard 1, the observation check (stateless): unknown names raise (a contract error, before any guard
runs); missing, non-finite or out-of-range readings put the fallback in charge for that step."""

from __future__ import annotations

import math
from collections.abc import Mapping

from policy_artefact import Artefact
from service import consistency
from service.actions.safety.constants import ArtefactConstants
from service.actions.safety.step import PASS, ObservationCheck, StepInputs, Verdict
from service.actions.safety.vocabulary import FallbackReason
from service.errors import InvalidInputError
from service.settings import Settings
from service.units import unit_hint


def check_observation(art: Artefact, observation: Mapping[str, float | None]) -> ObservationCheck:
    """Unknown names raise (a contract error); missing / non-finite / out-of-range readings are listed."""
    return check_readings(ArtefactConstants.of(art), observation)


def check_readings(c: ArtefactConstants, observation: Mapping[str, float | None]) -> ObservationCheck:
    """:func:`check_observation` on an artefact's constants."""
    unknown = sorted(set(observation) - c.obs_set)
    if unknown:
        raise InvalidInputError(
            f"observation has unknown name(s) {unknown}; family {c.family!r} observes {list(c.obs_names)}",
            f"observation.{unknown[0]}",
        )
    vec, lows, highs = c.obs_mid.copy(), c.obs_low, c.obs_high
    out = ObservationCheck(vec, {})
    for i, name in enumerate(c.obs_names):
        x = observation.get(name)
        lo, hi = lows[i], highs[i]
        if x is not None and lo <= x <= hi:  # the common case first, with no message built
            vec[i] = x
            out.usable[name] = float(x)
            continue
        unit = c.obs_units[i]
        where = f"observation.{name}"
        rng = f"[{lo:g}, {hi:g}] {unit}"
        if x is None:
            out.problems.append(
                (FallbackReason.MISSING, where, f"{where} is missing; send a number in {rng}")
            )
        elif not math.isfinite(x):
            msg = f"{where}={x} must be a finite number in {rng}"
            out.problems.append((FallbackReason.NON_FINITE, where, msg))
        elif not lo <= x <= hi:
            msg = f"{where}={x:g} is outside the plausible range {rng}{unit_hint(name, x, unit, lo, hi)}"
            out.problems.append((FallbackReason.OUT_OF_RANGE, where, msg))
        else:
            vec[i] = x
            out.usable[name] = float(x)
    for reason, where, msg in consistency.problems(out.usable):  # dry-bulb >= wet-bulb >= dew point
        out.problems.append((FallbackReason(reason), where, msg))
    return out


def observation_guard(_: None, x: StepInputs, s: Settings) -> Verdict:
    """The check's problems as the step's first reasons (each reason once, every message)."""
    problems = x.check.problems
    if not problems:
        return PASS
    return Verdict(
        tuple(dict.fromkeys(FallbackReason(p[0]) for p in problems)), tuple(p[2] for p in problems)
    )
