"""The fallback law's types (:mod:`policy_artefact.fallback_law` re-exports them): its constants
(:class:`FallbackTuning`), what it carries between steps (:class:`FallbackState`), where the roles sit in a
family's actions (:class:`ActionLayout`) and one step's readings (:class:`LawInputs`). Apart so that the
law's array path and its one-zone path (:mod:`policy_artefact.fallback_one`) share them."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policy_artefact.roles import DEFAULT_ROLES


@dataclass(frozen=True)
class FallbackTuning:
    """The law's constants: one set for every plant (see docs/service.md for the margins they give)."""

    gain: float = 0.4  # C of supply setpoint per C of zone error per step (the integral action)
    damping: float = 0.25  # C of supply setpoint per C change of zone error (the proportional action)
    max_supply_step_c: float = 1.5  # supply-setpoint rate limit, C per step
    tracking_window_c: float = 2.0  # command kept within this of the measured supply air (anti-windup)
    ramp_fraction: float = 0.1  # other actuators: max move per step, fraction of their range
    target_offset_c: float = (
        -0.3
    )  # the zone is driven to setpoint - offset (0.3 C above it: 0.7 C inside the edge)
    load_feedforward: float = 0.6  # fraction of the predicted load-driven dT change compensated at once
    # airflow feedforward: compensated in full up to ``cooling_fade_start_c`` above the target, fading out
    # over ``cooling_fade_width_c`` (a zone further above keeps the airflow ramp's extra cooling)
    cooling_fade_start_c: float = 0.45  # 0.75 C above the setpoint, where it was before the target moved up
    cooling_fade_width_c: float = 1.0
    # airflow regulated (not parked at its safe side): it settles at ``airflow_floor`` while the supply loop
    # has room, and rises towards the safe side as the supply command nears its cold bound (less than
    # ``airflow_headroom_c`` left), as the coil falls behind its setpoint (the measured supply air above
    # the command, over ``tracking_window_c``) or as the zone runs hot (from ``airflow_hot_c`` above the
    # target, fully ``airflow_hot_width_c`` further)
    airflow_floor: float = 0.5
    airflow_headroom_c: float = 2.0
    airflow_hot_c: float = 0.5
    airflow_hot_width_c: float = 0.5
    airflow_load_rise: float = 0.5  # a predicted IT-power rise of this fraction: the safe side at once
    idle_share: float = 0.3  # idle share of IT power assumed until the load model is fitted
    load_memory: float = 0.97  # forgetting factor per step of the IT power vs utilisation fit (~8 h)
    # humidity unit, velocity form like the supply setpoint: command moves per step by
    # humidity_gain * e + humidity_damping * (e - e_prev), e = RH - (setpoint - humidity_target_offset_rh)
    humidity_gain: float = 0.015  # command per %RH of humidity error per step (the integral action)
    humidity_damping: float = 0.02  # command per %RH change of humidity error (the proportional action)
    humidity_target_offset_rh: float = 0.0  # the zone's RH is driven to setpoint - offset


@dataclass
class FallbackState:
    """What the law carries between steps; built from the setpoints last applied at hand-over."""

    actions: np.ndarray  # (..., n_actions) last applied, manifest order
    error: np.ndarray | None = None  # last zone error (C); None right after hand-over
    utilisation: np.ndarray | None = None  # last observed utilisation
    load_fit: np.ndarray | None = None  # (..., 5) discounted sums [n, u, P, uu, uP] of (utilisation, power)
    humidity_error: np.ndarray | None = None  # last humidity error (%RH); None right after hand-over


@dataclass(frozen=True)
class ActionLayout:
    """Where the roles sit in a family's action vector, with the actuator bounds and safe-side values."""

    names: Sequence[str]
    low: np.ndarray
    high: np.ndarray
    conservative: np.ndarray
    supply: int
    airflow: int | None = None
    humidity_unit: int | None = None
    others: tuple[int, ...] = field(default=())
    coil_water: int | None = None  # one of ``others``: the coil's water setpoint, when the family has one

    @classmethod
    def build(
        cls,
        names: Sequence[str],
        low: Sequence[float] | np.ndarray,
        high: Sequence[float] | np.ndarray,
        conservative: Sequence[float] | np.ndarray,
        roles: Mapping[str, str] = DEFAULT_ROLES,
    ) -> ActionLayout:
        names = list(names)
        if roles["supply_setpoint"] not in names:
            raise ValueError(
                f"the fallback law needs the supply-setpoint action {roles['supply_setpoint']!r}; "
                f"actions are {names}"
            )
        supply = names.index(roles["supply_setpoint"])
        airflow = names.index(roles["airflow"]) if roles["airflow"] in names else None
        hum = names.index(roles["humidity_unit"]) if roles["humidity_unit"] in names else None
        others = tuple(i for i in range(len(names)) if i not in (supply, airflow, hum))
        water = roles["coil_water_setpoint"]
        coil_water = names.index(water) if water in names and names.index(water) in others else None
        return cls(
            names,
            np.asarray(low, dtype=np.float64),
            np.asarray(high, dtype=np.float64),
            np.asarray(conservative, dtype=np.float64),
            supply,
            airflow,
            hum,
            others,
            coil_water,
        )


@dataclass(frozen=True)
class LawInputs:
    """One step's readings (arrays broadcast over scenes); NaN marks a reading the caller does not trust."""

    zone_temperature: np.ndarray | float
    temperature_setpoint: np.ndarray | float
    supply_temperature: np.ndarray | float | None = None
    utilisation: np.ndarray | float | None = None
    it_power: np.ndarray | float | None = (
        None  # kW over the step just ended (the one ``state.utilisation`` scheduled)
    )
    zone_humidity: np.ndarray | float | None = None
    humidity_setpoint: np.ndarray | float | None = None

    @classmethod
    def from_readings(
        cls,
        readings: Mapping[str, Any],
        setpoints: Mapping[str, Any],
        observed: Collection[str],
        roles: Mapping[str, str] = DEFAULT_ROLES,
    ) -> LawInputs:
        """The law's inputs from readings and psi by name (scalars or one array per name), through ``roles``.

        A reading the family observes (``observed``) but ``readings`` lacks this step is NaN (not to be
        trusted: the load fit still counts the step); one the family does not observe is None (the term
        is off). The temperature setpoint is NaN when absent, the humidity setpoint None.
        """
        nan = float("nan")
        sa, u, p, rh = (
            roles["supply_temperature"],
            roles["utilisation"],
            roles["it_power"],
            roles["zone_humidity"],
        )
        return cls(
            zone_temperature=readings.get(roles["zone_temperature"], nan),
            temperature_setpoint=setpoints.get(roles["temperature_setpoint"], nan),
            supply_temperature=readings.get(sa, nan) if sa in observed else None,
            utilisation=readings.get(u, nan) if u in observed else None,
            it_power=readings.get(p, nan) if p in observed else None,
            zone_humidity=readings.get(rh, nan) if rh in observed else None,
            humidity_setpoint=setpoints.get(roles["humidity_setpoint"]),
        )


def humidity_sla(layout: ActionLayout, x: LawInputs) -> bool:
    """Whether the law holds a humidity band: then the airflow stays at its safe side (a lower airflow's
    colder coil dried z2-heavy-humid's room 3 %RH below a 58 %RH setpoint and swung its RH 4.3-4.9 %RH in
    2 h against 2.3-2.9 at full airflow, with the humidity gains tuned there)."""
    return layout.humidity_unit is not None and x.humidity_setpoint is not None  # the band, read or not
