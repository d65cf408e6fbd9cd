"""Task-family specifications: named, unit-annotated observations, actions, metrics, the (mu, psi) envelope.

Everything a controller, the offline pipeline or an artefact manifest needs to know about a family's
interface lives here, so names and bounds are defined once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from policy_artefact.plant_context import DESCRIPTIONS as CONTEXT_DESCRIPTIONS
from policy_artefact.plant_context import PREFIX as CONTEXT_PREFIX
from policy_artefact.plant_context import UNITS as CONTEXT_UNITS
from policy_artefact.plant_context import context_name
from policy_artefact.previous_action import PREFIX as PREVIOUS_PREFIX


class SpecError(ValueError):
    """A family name, mu or psi that is unknown, malformed or outside the envelope."""


@dataclass(frozen=True)
class Var:
    """One named physical quantity with its unit and physical bounds."""

    name: str
    unit: str
    low: float
    high: float
    description: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "low": self.low,
            "high": self.high,
            "description": self.description,
        }


# Observations -------------------------------------------------------------------------------------------
_OBS = {
    "zone_air_temperature": Var("zone_air_temperature", "C", 10.0, 45.0, "zone (return) air temperature"),
    "supply_air_temperature": Var("supply_air_temperature", "C", 5.0, 40.0, "CRAC supply-air temperature"),
    "it_power": Var("it_power", "kW", 0.0, 250.0, "IT electrical power of the zone"),
    "workload_utilisation": Var("workload_utilisation", "1", 0.0, 1.0, "scheduled AI workload now"),
    "workload_next": Var("workload_next", "1", 0.0, 1.0, "scheduled AI workload in the next step"),
    "outdoor_dry_bulb": Var("outdoor_dry_bulb", "C", -15.0, 45.0, "outdoor dry-bulb temperature"),
    "outdoor_wet_bulb": Var("outdoor_wet_bulb", "C", -15.0, 35.0, "outdoor wet-bulb temperature"),
    "time_of_day_sin": Var("time_of_day_sin", "1", -1.0, 1.0, "sin(2 pi hour / 24)"),
    "time_of_day_cos": Var("time_of_day_cos", "1", -1.0, 1.0, "cos(2 pi hour / 24)"),
    "zone_relative_humidity": Var("zone_relative_humidity", "%RH", 0.0, 100.0, "zone relative humidity"),
    "outdoor_relative_humidity": Var(
        "outdoor_relative_humidity", "%RH", 0.0, 100.0, "outdoor relative humidity"
    ),
    "chilled_water_temperature": Var(
        "chilled_water_temperature", "C", 3.0, 25.0, "chilled-water supply temperature"
    ),
    "condenser_water_temperature": Var(
        "condenser_water_temperature", "C", 5.0, 45.0, "condenser-water temperature leaving the tower"
    ),
}

# Actions ------------------------------------------------------------------------------------------------
_ACT = {
    "supply_air_temperature_setpoint": Var(
        "supply_air_temperature_setpoint", "C", 12.0, 28.0, "CRAC supply-air temperature setpoint"
    ),
    "airflow_fraction": Var("airflow_fraction", "1", 0.3, 1.0, "CRAC fan airflow as a fraction of design"),
    "dehumidifier_command": Var(
        "dehumidifier_command",
        "1",
        -1.0,
        1.0,
        "humidity unit: >0 dehumidify at that fraction of capacity, <0 humidify, 0 off",
    ),
    "chilled_water_setpoint": Var("chilled_water_setpoint", "C", 6.0, 18.0, "chiller leaving-water setpoint"),
    "tower_fan_speed": Var("tower_fan_speed", "1", 0.2, 1.0, "cooling-tower fan speed fraction"),
}

MU_SERVERS = Var("server_units", "servers", 100.0, 150.0, "installed server units in the zone")
PSI_TEMPERATURE = Var("temperature_setpoint", "C", 22.0, 27.0, "zone temperature SLA setpoint (band +-1 C)")
PSI_HUMIDITY = Var("humidity_setpoint", "%RH", 50.0, 60.0, "zone RH SLA setpoint (band +-5 %RH)")

# Metrics reported in every step's info (name -> unit).
METRICS: dict[str, str] = {
    "zone_air_temperature": "C",
    "zone_relative_humidity": "%RH",
    "supply_air_temperature": "C",
    "temperature_violation": "C",
    "humidity_violation": "%RH",
    "temperature_error": "C",
    "it_power": "kW",
    "crac_fan_power": "kW",
    "chiller_power": "kW",
    "chw_pump_power": "kW",
    "cw_pump_power": "kW",
    "tower_fan_power": "kW",
    "dehumidifier_power": "kW",
    "hvac_power": "kW",
    "coil_load": "kW",
    "heat_rejected": "kW",
    "chilled_water_temperature": "C",
    "condenser_water_temperature": "C",
    "pue": "1",
    "water": "L",
    "evaporation": "L",
    "drift": "L",
    "blowdown": "L",
    "wue": "L/kWh",
    "it_energy": "kWh",
    "hvac_energy": "kWh",
}

_BASE_OBS = (
    "zone_air_temperature",
    "supply_air_temperature",
    "it_power",
    "workload_utilisation",
    "workload_next",
    "outdoor_dry_bulb",
    "outdoor_wet_bulb",
    "time_of_day_sin",
    "time_of_day_cos",
)
_ZONE2_OBS = (*_BASE_OBS, "zone_relative_humidity", "outdoor_relative_humidity")
_PLANT_OBS = (*_BASE_OBS, "chilled_water_temperature", "condenser_water_temperature")
_BASE_ACT = ("supply_air_temperature_setpoint", "airflow_fraction")


@dataclass(frozen=True)
class FamilySpec:
    """Interface of one task family: what is observed, what is actuated, the envelope and the objective."""

    name: str
    title: str
    zone: str
    scene: str
    observations: tuple[Var, ...]
    actions: tuple[Var, ...]
    mu: tuple[Var, ...]
    psi: tuple[Var, ...]
    objective: str  # "energy" (o1), "water" (o2) or "energy+water"
    operator_objective: str
    sla: Mapping[str, float] = field(default_factory=dict)
    # (energy_weight per kWh of HVAC energy, water_weight per L of water) of the scalar objective; the
    # offline build's default ``objective`` section and the constant-action search both read these.
    objective_weights: tuple[float, float] = (1.0, 0.0)

    # names ------------------------------------------------------------------------------------------------
    @property
    def obs_names(self) -> list[str]:
        return [v.name for v in self.observations]

    @property
    def action_names(self) -> list[str]:
        return [v.name for v in self.actions]

    @property
    def mu_names(self) -> list[str]:
        return [v.name for v in self.mu]

    @property
    def psi_names(self) -> list[str]:
        return [v.name for v in self.psi]

    # normalisation (linear map between physical bounds and [-1, 1]) ---------------------------------------
    def _bounds(self, vars_: tuple[Var, ...]) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.array([v.low for v in vars_], dtype=np.float64),
            np.array([v.high for v in vars_], dtype=np.float64),
        )

    def action_to_physical(self, a: np.ndarray) -> np.ndarray:
        """Map normalised actions in [-1, 1] (clipped) to physical units, shape (..., n_actions)."""
        lo, hi = self._bounds(self.actions)
        a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        return lo + (a + 1.0) * 0.5 * (hi - lo)

    def physical_to_action(self, x: np.ndarray | Mapping[str, float]) -> np.ndarray:
        """Map physical actions (array or name -> value) to normalised [-1, 1] float32."""
        x = self._as_array(x, self.actions, "action")
        lo, hi = self._bounds(self.actions)
        return (2.0 * (x - lo) / (hi - lo) - 1.0).astype(np.float32)

    def obs_to_physical(self, o: np.ndarray) -> np.ndarray:
        lo, hi = self._bounds(self.observations)
        return lo + (np.asarray(o, dtype=np.float64) + 1.0) * 0.5 * (hi - lo)

    def physical_to_obs(self, x: np.ndarray | Mapping[str, float]) -> np.ndarray:
        """Map physical observations to the normalised float32 RL observation (may exceed [-1, 1])."""
        x = self._as_array(x, self.observations, "observation")
        lo, hi = self._bounds(self.observations)
        return (2.0 * (x - lo) / (hi - lo) - 1.0).astype(np.float32)

    @staticmethod
    def _as_array(x: np.ndarray | Mapping[str, float], vars_: tuple[Var, ...], what: str) -> np.ndarray:
        if isinstance(x, Mapping):
            missing = [v.name for v in vars_ if v.name not in x]
            if missing:
                raise SpecError(f"{what} is missing {missing}; expected names {[v.name for v in vars_]}")
            return np.array([float(x[v.name]) for v in vars_], dtype=np.float64)
        return np.asarray(x, dtype=np.float64)

    # previous-action observations (policy_artefact.previous_action) -----------------------------------------
    @property
    def previous_action_names(self) -> list[str]:
        """The observations that are previous actions (empty for the plain family interface)."""
        return [v.name for v in self.observations if v.name.startswith(PREVIOUS_PREFIX)]

    def with_previous_actions(self) -> FamilySpec:
        """This interface with every action's previous value appended to the observations (idempotent):
        a policy that sees the setpoints of the last step can act in velocity form (integral action)."""
        if self.previous_action_names:
            return self
        prev = tuple(
            Var(PREVIOUS_PREFIX + a.name, a.unit, a.low, a.high, f"{a.name} in force during the last step")
            for a in self.actions
        )
        return replace(self, observations=(*self.observations, *prev))

    # plant-context observations (policy_artefact.plant_context) ---------------------------------------------
    @property
    def plant_context_names(self) -> list[str]:
        """The observations that are identified plant parameters (empty for the plain family interface)."""
        return [v.name for v in self.observations if v.name.startswith(CONTEXT_PREFIX)]

    @property
    def plant_context_bounds(self) -> dict[str, tuple[float, float]]:
        """plant parameter -> (low, high) of its context observation (the training plants' range)."""
        return {
            v.name.removeprefix(CONTEXT_PREFIX): (float(v.low), float(v.high))
            for v in self.observations
            if v.name.startswith(CONTEXT_PREFIX)
        }

    def with_plant_context(self, bounds: Mapping[str, tuple[float, float]]) -> FamilySpec:
        """This interface with each plant parameter of `bounds` (name -> (low, high), the training plants'
        range) appended to the observations; the plant's own value fills it (``DCManager``)."""
        have = set(self.plant_context_names)
        extra = []
        for name, (lo, hi) in bounds.items():
            if name not in CONTEXT_UNITS:
                raise SpecError(f"plant context {name!r}: expected one of {sorted(CONTEXT_UNITS)}")
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise SpecError(f"plant context {name}: need finite low < high, got ({lo}, {hi})")
            if context_name(name) not in have:
                extra.append(
                    Var(
                        context_name(name),
                        CONTEXT_UNITS[name],
                        float(lo),
                        float(hi),
                        CONTEXT_DESCRIPTIONS[name],
                    )
                )
        return replace(self, observations=(*self.observations, *extra)) if extra else self

    def interface(
        self, previous_action: bool = False, plant_context: Mapping[str, tuple[float, float]] | None = None
    ) -> FamilySpec:
        """The policy interface: previous actions, then plant context, appended in that order."""
        fam = self.with_previous_actions() if previous_action else self
        return fam.with_plant_context(plant_context) if plant_context else fam

    # envelope ---------------------------------------------------------------------------------------------
    def parse_mu(self, mu: Any) -> dict[str, float]:
        return _parse_params(mu, self.mu, "mu", self.name)

    def parse_psi(self, psi: Any) -> dict[str, float]:
        return _parse_params(psi, self.psi, "psi", self.name)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "zone": self.zone,
            "observations": [v.as_dict() for v in self.observations],
            "actions": [v.as_dict() for v in self.actions],
            "mu": [v.as_dict() for v in self.mu],
            "psi": [v.as_dict() for v in self.psi],
            "objective": self.objective,
            "operator_objective": self.operator_objective,
            "sla": dict(self.sla),
        }


def _parse_params(value: Any, vars_: tuple[Var, ...], what: str, family: str) -> dict[str, float]:
    """Accept a scalar (single-dimension only), a sequence or a mapping; check finiteness and envelope."""
    names = [v.name for v in vars_]
    ranges = ", ".join(f"{v.name} in [{v.low:g}, {v.high:g}] {v.unit}" for v in vars_)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        missing = [n for n in names if n not in value]
        if unknown or missing:
            raise SpecError(
                f"family {family!r}: {what} must have exactly {names}; "
                f"unknown {unknown}, missing {missing} (valid: {ranges})"
            )
        raw = [value[n] for n in names]
    elif np.isscalar(value) and len(vars_) == 1:
        raw = [value]
    else:
        try:
            raw = list(value)
        except TypeError:
            raise SpecError(f"family {family!r}: {what} must be a mapping {names} ({ranges})") from None
        if len(raw) != len(vars_):
            raise SpecError(f"family {family!r}: {what} needs {len(vars_)} values {names} ({ranges})")
    out: dict[str, float] = {}
    for v, r in zip(vars_, raw, strict=True):
        try:
            x = float(r)
        except (TypeError, ValueError):
            raise SpecError(f"family {family!r}: {what}.{v.name}={r!r} is not a number ({ranges})") from None
        if not np.isfinite(x):
            raise SpecError(f"family {family!r}: {what}.{v.name} must be finite ({ranges})")
        if not v.low - 1e-9 <= x <= v.high + 1e-9:
            raise SpecError(
                f"family {family!r}: {what}.{v.name}={x:g} {v.unit} is outside the envelope "
                f"[{v.low:g}, {v.high:g}]"
            )
        out[v.name] = x
    return out


def _vars(table: dict[str, Var], names: tuple[str, ...]) -> tuple[Var, ...]:
    return tuple(table[n] for n in names)


# Family (e)'s combined objective weighs one litre of cooling-tower water like 0.5 kWh of HVAC energy. This
# is the weight the committed models/e artefact was built and evaluated with (its resolved_config.yaml).
WATER_KWH_PER_L = 0.5

_O1 = "Minimise HVAC electrical power (PUE) while keeping the zone air temperature inside its SLA band."
FAMILIES: dict[str, FamilySpec] = {
    "a": FamilySpec(
        name="a",
        title="Zone 1, one CRAC: temperature SLA, HVAC power",
        zone="zone1",
        scene="zone1",
        observations=_vars(_OBS, _BASE_OBS),
        actions=_vars(_ACT, _BASE_ACT),
        mu=(MU_SERVERS,),
        psi=(PSI_TEMPERATURE,),
        objective="energy",
        operator_objective=_O1,
        sla={"temperature_band": 1.0},
    ),
    "b": FamilySpec(
        name="b",
        title="Zone 2, CRAC + dehumidifier: temperature SLA, HVAC power",
        zone="zone2",
        scene="zone2",
        observations=_vars(_OBS, _ZONE2_OBS),
        actions=_vars(_ACT, (*_BASE_ACT, "dehumidifier_command")),
        mu=(MU_SERVERS,),
        psi=(PSI_TEMPERATURE,),
        objective="energy",
        operator_objective=_O1,
        sla={"temperature_band": 1.0},
    ),
    "c": FamilySpec(
        name="c",
        title="Zone 2: temperature and humidity SLA, HVAC power",
        zone="zone2",
        scene="zone2",
        observations=_vars(_OBS, _ZONE2_OBS),
        actions=_vars(_ACT, (*_BASE_ACT, "dehumidifier_command")),
        mu=(MU_SERVERS,),
        psi=(PSI_TEMPERATURE, PSI_HUMIDITY),
        objective="energy",
        operator_objective="Minimise HVAC electrical power while keeping zone air temperature and relative "
        "humidity inside their SLA bands.",
        sla={"temperature_band": 1.0, "humidity_band": 5.0},
    ),
    "d": FamilySpec(
        name="d",
        title="Zone 1 + chiller + cooling tower: temperature SLA, water (WUE)",
        zone="zone1",
        scene="zone1",
        observations=_vars(_OBS, _PLANT_OBS),
        actions=_vars(_ACT, (*_BASE_ACT, "chilled_water_setpoint", "tower_fan_speed")),
        mu=(MU_SERVERS,),
        psi=(PSI_TEMPERATURE,),
        objective="water",
        operator_objective="Minimise cooling-tower water consumption (WUE) while keeping the zone air "
        "temperature inside its SLA band.",
        sla={"temperature_band": 1.0},
        objective_weights=(0.0, 1.0),
    ),
    "e": FamilySpec(
        name="e",
        title="Zone 1 + chiller + cooling tower: temperature SLA, power and water",
        zone="zone1",
        scene="zone1",
        observations=_vars(_OBS, _PLANT_OBS),
        actions=_vars(_ACT, (*_BASE_ACT, "chilled_water_setpoint", "tower_fan_speed")),
        mu=(MU_SERVERS,),
        psi=(PSI_TEMPERATURE,),
        objective="energy+water",
        operator_objective="Minimise both HVAC power and cooling-tower water while keeping the zone air "
        "temperature inside its SLA band.",
        sla={"temperature_band": 1.0},
        objective_weights=(1.0, WATER_KWH_PER_L),
    ),
}


def get_family(name: str) -> FamilySpec:
    """Return the family spec or raise SpecError listing the valid names. A site artefact's family id
    ``<family>@<site>`` (policy_artefact FORMAT.md) has its base family's interface, so it names that."""
    try:
        return FAMILIES[str(name).split("@", 1)[0].lower()]
    except KeyError:
        raise SpecError(f"unknown family {name!r}; valid families are {sorted(FAMILIES)}") from None
