"""mu as the identified plant: a small vector of plant parameters a site's trend log can pin down.

The committed artefacts' hypernetworks take ``server_units``; a, b, d and e also read the airflow per kW as a
plant-context input (policy_artefact.plant_context). The identified mu adds what else changes
the optimal policy and can be recovered from 15-minute BMS data; ``server_units`` maps onto it
(``it_design_load = server_units x server_peak_power``), so existing clients keep working. The reasons for
each parameter (identifiability, effect on the policy) are in docs/plant.md, section "mu: identifiable plant
parameters".

Reading ``Scene`` -> mu (the truth of a scene or variant) and mu -> ``Scene`` (a calibrated scene) is done here,
once, so the identification, the trend-log generator and the evaluation agree on the definitions. The
parameter table itself (names, units, ranges, the reference inlet) is the contract's `policy_artefact.plant_mu`,
which the service's online estimator reads too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from plant.psychro import AIR_DENSITY, CP_AIR
from plant.scene import Scene
from policy_artefact.plant_mu import CP_SUPPLY_AIR, INLET_REFERENCE_C, MU_NAMES, MU_PARAMETERS


@dataclass(frozen=True)
class PlantMu:
    """The identified plant parameters, in the units of `MU_PARAMETERS`."""

    it_design_load: float
    airflow_per_it_kw: float
    thermal_capacity: float
    inlet_sensitivity: float
    idle_fraction: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def server_units(self, peak_kw_per_server: float) -> float:
        """The committed artefacts' mu: installed servers of `peak_kw_per_server` each."""
        return self.it_design_load / peak_kw_per_server


SLOPE_STEP_K = 1e-3  # K: right-difference step of the inlet slope (exact on the leakage line)


def _it_power(scene: Scene, n: float, util: float, t_in: float) -> tuple[float, float]:
    """IT power (kW) and its slope (kW/K, right derivative) at inlet `t_in`, from the simulator's own model
    (electronics with leakage plus server fans: ``plant.assets.rack_it_power`` and ``server_inlet_power``)."""
    from plant import assets

    p = scene.params()
    base = assets.rack_it_power(p, float(n), float(util))

    def total(t: float) -> float:
        chip, fans, _ = assets.server_inlet_power(p, float(n), base, t)
        return float(chip + fans)

    power = total(t_in)
    return power, (total(t_in + SLOPE_STEP_K) - power) / SLOPE_STEP_K


def mu_of_scene(scene: Scene, server_units: float | None = None) -> PlantMu:
    """The true mu of a scene with `server_units` installed (default: the scene's own count).

    The IT terms are stated at the reference inlet `INLET_REFERENCE_C` (see plant.identify.greybox): design
    load = IT power at full utilisation there, idle fraction = power at zero over full utilisation there,
    inlet sensitivity = the slope there relative to the design load. Without inlet physics (today's nominal
    scenes) design load = server_units x server_peak_power, the documented server_units mapping.
    """
    n = scene.server_units if server_units is None else float(server_units)
    load, slope = _it_power(scene, n, 1.0, INLET_REFERENCE_C)
    idle, _ = _it_power(scene, n, 0.0, INLET_REFERENCE_C)
    r = scene.room
    c_air = r["air_volume"] * AIR_DENSITY * CP_AIR * r["air_capacity_multiplier"] / 1000.0
    return PlantMu(
        it_design_load=load,
        airflow_per_it_kw=float(scene.acu["design_airflow"]) / load,
        thermal_capacity=c_air + float(r["mass_heat_capacity"]),
        inlet_sensitivity=100.0 * slope / load,
        idle_fraction=idle / load,
    )


def mu_from_server_units(scene: Scene, server_units: float) -> PlantMu:
    """The documented mapping for clients that still post ``server_units``: the scene's sizing otherwise."""
    return mu_of_scene(scene, server_units)


def check_mu(values: Mapping[str, float]) -> PlantMu:
    """Validate a mu mapping by name and physical range; the error names the parameter."""
    missing = [n for n in MU_NAMES if n not in values]
    unknown = sorted(set(values) - set(MU_NAMES))
    if missing or unknown:
        raise ValueError(f"mu must have exactly {list(MU_NAMES)}; missing {missing}, unknown {unknown}")
    for v in MU_PARAMETERS:
        x = float(values[v.name])
        if not v.low <= x <= v.high:
            raise ValueError(f"mu.{v.name}={x:g} {v.unit} outside the physical range [{v.low:g}, {v.high:g}]")
    return PlantMu(**{n: float(values[n]) for n in MU_NAMES})


__all__ = [
    "CP_SUPPLY_AIR",
    "INLET_REFERENCE_C",
    "MU_NAMES",
    "MU_PARAMETERS",
    "PlantMu",
    "check_mu",
    "mu_from_server_units",
    "mu_of_scene",
]
