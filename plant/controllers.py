"""Classical controllers for the plant: the rule-based reference a BMS would run without DCoPilot.

`PIController` is a discrete PI loop on zone air temperature that moves the supply-air setpoint (airflow
fixed), with a relative-humidity rule for the dehumidifier/humidifier of zone 2 and fixed water-side
setpoints. It is the baseline of the `plant day` command and the PID method of the evaluation (its gains are
tuned there, not here). The emulator's local law when the service does not answer is `FallbackController`
(`plant.bms.failsafe`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plant.spec import FamilySpec, get_family
from policy_artefact.fallback_law import (
    DEFAULT_ROLES,
    SAFE_SIDE,
    ActionLayout,
    FallbackState,
    FallbackTuning,
    LawInputs,
    cold_start,
    fallback_step,
)


@dataclass
class PIController:
    """PI on zone temperature -> supply-air setpoint; humidity and water side by simple rules.

    The loop tracks `target = setpoint + offset` (offset < band keeps a margin to the upper SLA edge);
    the integral is clamped to the actuator range (anti-windup).
    """

    family: FamilySpec
    kp: float = 2.0  # C of supply-air setpoint per C of zone error
    ki: float = 0.25  # C per C per 15-minute step
    offset: float = 0.5  # C above the SLA setpoint
    airflow: float = 0.8  # fixed airflow fraction
    chilled_water_setpoint: float = 10.0
    tower_fan_speed: float = 0.7
    humidity_gain: float = 0.03  # command per %RH above target; ~18 %RH per step at full command
    _integral: float = field(default=0.0, init=False)

    @classmethod
    def for_family(cls, family: str, **gains: float) -> PIController:
        return cls(family=get_family(family), **gains)

    def reset(self) -> None:
        self._integral = 0.0

    def act(self, obs: Mapping[str, float], psi: Mapping[str, float]) -> dict[str, float]:
        """Physical setpoints by name from a physical observation and the SLA spec."""
        out, integral = pi_law(
            self.family,
            float(obs["zone_air_temperature"]),
            float(psi["temperature_setpoint"]),
            self._integral,
            {k: getattr(self, k) for k in GAINS},
            rh=float(obs.get("zone_relative_humidity", 50.0)),
            rh_target=float(psi.get("humidity_setpoint", 55.0)),
        )
        self._integral = float(integral)
        return {k: float(v) for k, v in out.items()}


GAINS = ("kp", "ki", "offset", "airflow", "chilled_water_setpoint", "tower_fan_speed", "humidity_gain")


def pi_law(
    family: FamilySpec,
    zone_temperature: Any,
    setpoint: Any,
    integral: Any,
    gains: Mapping[str, Any],
    rh: Any = None,
    rh_target: Any = None,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The PI law, once, for a scalar or an array of envs: (setpoints by name, new integral).

    Gains may be scalars or per-env arrays (tuning batches); every output is clipped to its actuator
    bounds. `rh`/`rh_target` are only read by families with a dehumidifier.
    """
    bounds = {v.name: (v.low, v.high) for v in family.actions}
    lo, hi = bounds["supply_air_temperature_setpoint"]
    err = np.asarray(zone_temperature, dtype=np.float64) - (setpoint + gains["offset"])
    nominal = setpoint - 6.0
    integral = np.clip(integral + gains["ki"] * err, lo - nominal, hi - nominal)
    out = {
        "supply_air_temperature_setpoint": np.clip(nominal - gains["kp"] * err - integral, lo, hi),
        "airflow_fraction": np.broadcast_to(gains["airflow"], err.shape),
    }
    if "dehumidifier_command" in bounds:
        out["dehumidifier_command"] = np.clip(gains["humidity_gain"] * (rh - rh_target), -1.0, 1.0)
    if "chilled_water_setpoint" in bounds:
        out["chilled_water_setpoint"] = np.broadcast_to(gains["chilled_water_setpoint"], err.shape)
        out["tower_fan_speed"] = np.broadcast_to(gains["tower_fan_speed"], err.shape)
    return {k: np.clip(v, *bounds[k]) for k, v in out.items()}, integral


class FallbackController:
    """The safety net's fallback law (:mod:`policy_artefact.fallback_law`) on a batch of plant scenes.

    The same law the service runs when it does not trust the policy; the emulator uses it when the service
    is unreachable and ``python -m plant safety-eval`` measures it alone on every plant variant. Actuator
    bounds come from the family, safe-side values from the artefact contract's defaults.
    """

    def __init__(self, family: str | FamilySpec, tuning: FallbackTuning | None = None) -> None:
        self.family = family if isinstance(family, FamilySpec) else get_family(family)
        fs = self.family
        self.tuning = tuning or FallbackTuning()
        self.layout = ActionLayout.build(
            fs.action_names,
            [v.low for v in fs.actions],
            [v.high for v in fs.actions],
            [SAFE_SIDE.get(v.name, 0.5 * (v.low + v.high)) for v in fs.actions],
        )
        self.state: FallbackState | None = None

    def hand_over(self, last_applied: np.ndarray) -> None:
        """Start from the setpoints last applied (n, n_actions): bumpless transfer."""
        self.state = FallbackState(np.array(last_applied, dtype=np.float64, ndmin=2))

    def act_batch(self, obs: np.ndarray, psi: Mapping[str, np.ndarray]) -> np.ndarray:
        """Physical observations (n, obs_dim) and psi arrays -> physical actions (n, n_actions)."""
        names = self.family.obs_names
        obs = np.atleast_2d(obs)
        readings = {name: obs[:, i] for i, name in enumerate(names)}
        if self.state is None:  # cold start: the measured supply air is what was last applied
            sa = readings.get(DEFAULT_ROLES["supply_temperature"])
            self.hand_over(cold_start(self.layout, sa, scenes=obs.shape[0]))
        assert self.state is not None
        x = LawInputs.from_readings(readings, psi, names)
        out, self.state = fallback_step(x, self.state, self.layout, self.tuning)
        return out
