"""Plant-context observations: identified plant parameters the generated policy reads beside the readings.

The optimal setpoints depend on how much air the cooling unit moves per kW of IT load: the coil must take
out ``P_IT = m f c_p (T_zone - T_supply)``, so a room with less airflow per kW needs colder supply air or
more fan for the same zone temperature. A policy that does not know that ratio learns the average of its
training plants' answers and rides the band edge with too little air on a plant below that average (the
held-out ``z1-combined`` measurement in docs/evaluation.md). With the ratio as an input it can tell them
apart and interpolate between the training plants.

An artefact declares such an observation in its manifest's ``observations`` list as
``{"name": "plant_<parameter>", "unit", "low", "high", "plant_parameter": "<parameter>", <nominal rule>}``;
``<parameter>`` is one of :data:`PARAMETERS` (names of :data:`policy_artefact.plant_mu.MU_NAMES`), the
nominal rule ``"nominal_design_airflow": <kg/s>`` for the airflow per kW and ``"nominal_value": <%/K>`` for
the inlet sensitivity (:data:`NOMINAL_KEYS`), and ``low``/``high`` span the training plants (the trained
envelope of that input). The inlet sensitivity matters where it changes the optimal policy: on a plant whose
IT power rises with the inlet, a warmer zone adds IT heat, so the optimum rides the band differently from a
plant with flat IT power at the same airflow per kW. Who fills it in:

- offline (training, rollouts, evaluation): the plant's own value (``plant.identify.mu_of_scene`` of its
  scene at the installed servers);
- the service: the client's value when it sends one (a BMS integrator who knows the unit's design airflow),
  else the zone's online estimate (``service.telemetry.plant_context_estimate``) when its status is ``ok`` or
  ``outside_envelope``, an ``uncertain`` one blended with the nominal value, else the nominal value
  :func:`nominal_value` at the active spec's IT design load (service.policies.plant_context). The value is
  clipped into ``[low, high]``: outside the trained envelope the policy is not extrapolated (it reads the
  nearest edge), and the zone view flags the estimate as ``outside_envelope``.

Defined once here so that training and serving agree.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol


class Bounded(Protocol):
    """A manifest variable with a trained range (``policy_artefact.manifest.Var``, structurally: the
    manifest imports this module, so this module names no manifest type)."""

    def clip(self, value: float) -> float: ...


class ContextEntry(Protocol):
    """A manifest observation as the plant-context rules read it (``policy_artefact.manifest.Observation``)."""

    @property
    def name(self) -> str: ...

    @property
    def plant_parameter(self) -> str | None: ...

    @property
    def nominal(self) -> float | None: ...


PREFIX = "plant_"
AIRFLOW = "airflow_per_it_kw"
SENSITIVITY = "inlet_sensitivity"
# the plant parameters a policy may read (a subset of plant_mu.MU_NAMES); a build chooses which
# (offline EnvConfig.context_parameters), the airflow first
PARAMETERS = (AIRFLOW, SENSITIVITY)
UNITS = {AIRFLOW: "kg/s/kW", SENSITIVITY: "%/K"}
DESCRIPTIONS = {
    AIRFLOW: "cooling-unit design airflow per kW of IT design load (identified plant)",
    SENSITIVITY: "IT power rise per K of server inlet at 25 C (identified plant)",
}
# the manifest key of each parameter's nominal rule: the nominal plant's design airflow (kg/s, divided by
# the zone's IT design load) or its value itself
NOMINAL_KEYS = {AIRFLOW: "nominal_design_airflow", SENSITIVITY: "nominal_value"}
# absolute spread of the nominal value for an unknown site (the service's blend of an uncertain estimate):
# the nominal plant's 0 %/K is no relative guess; real servers span 0-8 %/K above their fan threshold
NOMINAL_ABS_SD = {SENSITIVITY: 3.0}


def context_name(parameter: str) -> str:
    """The observation name of plant parameter `parameter`."""
    return PREFIX + parameter


def context_map(observations: Sequence[ContextEntry]) -> dict[str, str]:
    """observation name -> plant parameter, for the manifest observations that are plant context."""
    return {o.name: o.plant_parameter for o in observations if o.plant_parameter}


def nominal_value(entry: ContextEntry, it_design_load_kw: float) -> float:
    """The entry's parameter on the artefact's nominal plant at IT design load `it_design_load_kw` (kW)."""
    par, nominal = entry.plant_parameter, entry.nominal
    if par == AIRFLOW and nominal is not None:
        return nominal / max(float(it_design_load_kw), 1e-9)
    if par == SENSITIVITY and nominal is not None:
        return nominal
    raise ValueError(f"no nominal rule for plant parameter {par!r}")


def clipped(entry: Bounded, value: float) -> float:
    """`value` inside the entry's trained range ``[low, high]``."""
    return entry.clip(value)
