"""SimReady scene files: `Building -> Rooms | Plant -> Racks, ACUs, Dehumidifiers | Chillers, Pumps, Towers`.

A scene is YAML in which every asset parameter is `{value, unit}`. `load_scene` validates names, units and
physical ranges and reports the dotted path of the first bad field. `Scene.params()` flattens the scene into
the float64 vector the simulator kernel reads (layout in `plant.kernel_layout`). Scene variants (mu) are made by
`Scene.with_servers(n)`, which rescales servers per rack.

Optional fields (defaults switch the physics off, as in scenes written before it existed): the rack's
inlet-temperature leakage and server fans (`RACK_DEFAULTS`), the room's `sensors` (noise and lag of
the zone readings, `SENSOR_DEFAULTS`), the room's contained aisle and sub-step divisor (`ROOM_DEFAULTS`),
the coil's capacity limit (`ACU_DEFAULTS`), the room's `local_loop` (the site's fan PI of a supervisory
zone, `LOOP_DEFAULTS`) and its `workload` (a step load schedule, `plant.workload.StepLoad`); docs/plant.md
tables them with units. A file with `base:` is an overlay on a full scene (`apply_overlay`):
the plant variants in `scenes/variants/` are written that way (registry in `plant.variants`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from plant import kernel_layout as kl
from plant.loop_config import INTEGRATIONS, LOOP_DEFAULTS, LOOP_POINTS, LOOP_SCHEMA
from plant.psychro import AIR_DENSITY, CP_AIR
from plant.workload import StepLoad, WorkloadError, parse_step_load

SCENE_DIR = Path(__file__).parent / "scenes"


class SceneError(ValueError):
    """A scene file with a missing, unknown or out-of-range field; the message names its path."""


# name -> (unit, low, high) for every asset type.
ROOM_SCHEMA = {
    "air_volume": ("m3", 50.0, 1e5),
    "air_capacity_multiplier": ("1", 1.0, 20.0),
    "mass_heat_capacity": ("MJ/K", 0.1, 1e4),
    "mass_air_conductance": ("kW/K", 0.1, 1e4),
    "it_heat_to_air_fraction": ("1", 0.0, 1.0),
    "envelope_ua": ("kW/K", 0.0, 100.0),
    "outdoor_air_flow": ("kg/s", 1e-3, 50.0),
    # real-site fields (optional; the defaults are today's open, well-mixed room at the 60 s sub-step)
    "rack_inlet_recirculation": ("1", 0.0, 1.0),
    "substep_divisor": ("1", 1.0, 15.0),
}
ROOM_DEFAULTS = {"rack_inlet_recirculation": 1.0, "substep_divisor": 1.0}
RACK_SCHEMA = {
    "count": ("racks", 1.0, 1000.0),
    "servers_per_rack": ("servers", 0.0, 100.0),
    "server_idle_power": ("kW", 0.0, 20.0),
    "server_peak_power": ("kW", 0.01, 40.0),
    # IT power model beyond idle-to-peak (optional; the defaults below switch it off)
    "inlet_sensitivity": ("1/K", 0.0, 0.2),
    "inlet_reference_temperature": ("C", 0.0, 40.0),
    "fan_power": ("kW", 0.0, 5.0),
    "fan_min_speed": ("1", 0.05, 1.0),
    "fan_ramp_start": ("C", 0.0, 45.0),
    "fan_ramp": ("1/K", 0.0, 1.0),
}
# Optional fields and their defaults: no inlet sensitivity, no modelled server fans (today's scenes).
RACK_DEFAULTS = {
    "inlet_sensitivity": 0.0,
    "inlet_reference_temperature": 24.0,
    "fan_power": 0.0,
    "fan_min_speed": 0.3,
    "fan_ramp_start": 24.0,
    "fan_ramp": 0.07,
}
# Zone sensors the controller reads (optional; default ideal): white noise and a lag in control steps.
SENSOR_SCHEMA = {
    "zone_temperature_noise": ("K", 0.0, 2.0),
    "zone_humidity_noise": ("%RH", 0.0, 10.0),
    "measurement_lag": ("steps", 0.0, 4.0),
}
SENSOR_DEFAULTS = {"zone_temperature_noise": 0.0, "zone_humidity_noise": 0.0, "measurement_lag": 0.0}
ACU_SCHEMA = {
    "design_airflow": ("kg/s", 0.5, 500.0),
    "design_fan_power": ("kW", 0.1, 500.0),
    "min_airflow_fraction": ("1", 0.05, 1.0),
    "coil_max_contact_factor": ("1", 0.3, 0.99),
    "coil_adp_approach": ("K", 0.0, 10.0),
    "coil_capacity": ("kW", 0.0, 1e5),  # sensible limit; 0 = unlimited (the nominal scenes)
}
ACU_DEFAULTS = {"coil_capacity": 0.0}

DEHUM_SCHEMA = {
    "airflow": ("kg/s", 0.01, 50.0),
    "contact_factor": ("1", 0.1, 0.99),
    "evaporator_temperature": ("C", -5.0, 20.0),
    "rated_power": ("kW", 0.01, 100.0),
    "humidifier_capacity": ("kg/h", 0.0, 500.0),
    "humidifier_power": ("kW", 0.0, 100.0),
}
PLANT_SCHEMA = {"chilled_water_reset_offset": ("K", 0.0, 20.0)}
CHILLER_SCHEMA = {
    "capacity": ("kW", 1.0, 1e5),
    "carnot_efficiency": ("1", 0.1, 0.9),
    "evaporator_approach": ("K", 0.0, 10.0),
    "condenser_approach": ("K", 0.0, 10.0),
    "part_load_coefficient": ("1", 0.0, 0.9),
    "min_lift": ("K", 1.0, 40.0),
    "chilled_water_min": ("C", 1.0, 25.0),
    "chilled_water_max": ("C", 1.0, 30.0),
}
PUMP_SCHEMA = {
    "loop": ("loop", None, None),
    "design_flow": ("kg/s", 0.1, 1e4),
    "design_power": ("kW", 0.0, 1e3),
    "min_flow_fraction": ("1", 0.05, 1.0),
}
TOWER_SCHEMA = {
    "design_airflow": ("kg/s", 0.1, 1e4),
    "design_fan_power": ("kW", 0.0, 1e3),
    "ntu_design": ("1", 0.1, 10.0),
    "ntu_airflow_exponent": ("1", 0.0, 2.0),
    "natural_draft_fraction": ("1", 0.0, 0.5),
    "drift_fraction": ("1", 0.0, 0.01),
    "cycles_of_concentration": ("1", 1.5, 20.0),
    "default_fan_speed": ("1", 0.0, 1.0),
}


def _field(node: Any, key: str, path: str, schema: dict) -> Any:
    unit, lo, hi = schema[key]
    if not isinstance(node, dict) or key not in node:
        raise SceneError(f"{path}.{key}: missing (expected {{value, unit: {unit!r}}})")
    item = node[key]
    if not isinstance(item, dict) or "value" not in item or "unit" not in item:
        raise SceneError(f"{path}.{key}: expected a mapping {{value, unit: {unit!r}}}, got {item!r}")
    if str(item["unit"]) != unit:
        raise SceneError(f"{path}.{key}: unit {item['unit']!r} is not the expected {unit!r}")
    value = item["value"]
    if lo is None:
        return value
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SceneError(f"{path}.{key}: value {value!r} is not a number") from None
    if not np.isfinite(x) or not lo <= x <= hi:
        raise SceneError(f"{path}.{key}: value {x:g} {unit} outside the physical range [{lo:g}, {hi:g}]")
    return x


def _asset(node: Any, path: str, schema: dict, defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    if not isinstance(node, dict):
        raise SceneError(f"{path}: expected a mapping of parameters, got {type(node).__name__}")
    unknown = sorted(set(node) - set(schema) - {"name"})
    if unknown:
        raise SceneError(f"{path}: unknown field(s) {unknown}; valid fields are {sorted(schema)}")
    defaults = defaults or {}
    out = {
        k: defaults[k] if k in defaults and k not in node else _field(node, k, path, schema) for k in schema
    }
    out["name"] = str(node.get("name", path))
    return out


def _list(node: Any, key: str, path: str, min_len: int, max_len: int) -> list:
    items = node.get(key) if isinstance(node, dict) else None
    if items is None:
        items = []
    if not isinstance(items, list):
        raise SceneError(f"{path}.{key}: expected a list")
    if not min_len <= len(items) <= max_len:
        raise SceneError(f"{path}.{key}: expected {min_len}..{max_len} entries, got {len(items)}")
    return items


@dataclass(frozen=True)
class Scene:
    """A validated scene; `room`, `rack`, `acu`, ... are name -> value dicts in the schema units."""

    name: str
    weather_file: str
    room: dict[str, Any]
    rack: dict[str, Any]
    acu: dict[str, Any]
    dehumidifier: dict[str, Any] | None
    plant: dict[str, Any]
    chiller: dict[str, Any]
    chw_pump: dict[str, Any]
    cw_pump: dict[str, Any]
    tower: dict[str, Any]
    sensors: dict[str, float] = field(default_factory=lambda: dict(SENSOR_DEFAULTS))
    local_loop: dict[str, Any] = field(default_factory=lambda: dict(LOOP_DEFAULTS))
    workload: StepLoad | None = None  # None: the seeded bursty AI workload (plant.workload)

    @property
    def integration(self) -> str:
        """`direct` (the airflow fraction is the controller's action) or `supervisory` (the site's fan PI
        holds `local_loop.controlled_temperature` at the loop setpoint; plant.local_loop)."""
        return str(self.local_loop["integration"])

    @property
    def cooling_sizing(self) -> float | None:
        """The coil's capacity limit over the IT design load (x), None for an unlimited coil."""
        cap = float(self.acu["coil_capacity"])
        return cap / (self.server_units * self.rack["server_peak_power"]) if cap > 0 else None

    @property
    def server_units(self) -> float:
        return float(self.rack["count"] * self.rack["servers_per_rack"])

    def with_servers(self, n: float) -> Scene:
        """Scene variant with `n` installed server units spread over the same racks (mu)."""
        rack = dict(self.rack, servers_per_rack=float(n) / self.rack["count"])
        return replace(self, rack=rack)

    def params(self) -> np.ndarray:
        """Flatten into the kernel parameter vector (layout: plant.kernel_layout.P_*)."""
        r, k, a, pl, ch, cp, cw, tw = (
            self.room,
            self.rack,
            self.acu,
            self.plant,
            self.chiller,
            self.chw_pump,
            self.cw_pump,
            self.tower,
        )
        p = np.zeros(kl.N_PARAMS)
        p[kl.P_C_AIR] = r["air_volume"] * AIR_DENSITY * CP_AIR * r["air_capacity_multiplier"]
        p[kl.P_M_AIR] = r["air_volume"] * AIR_DENSITY
        p[kl.P_C_MASS] = r["mass_heat_capacity"] * 1000.0
        p[kl.P_K_MASS] = r["mass_air_conductance"]
        p[kl.P_F_AIR] = r["it_heat_to_air_fraction"]
        p[kl.P_UA] = r["envelope_ua"]
        p[kl.P_M_OA] = r["outdoor_air_flow"]
        p[kl.P_IDLE] = k["server_idle_power"]
        p[kl.P_PEAK] = k["server_peak_power"]
        p[kl.P_IT_SENS] = k["inlet_sensitivity"]
        p[kl.P_IT_TREF] = k["inlet_reference_temperature"]
        p[kl.P_SFAN_POWER] = k["fan_power"]
        p[kl.P_SFAN_MIN] = k["fan_min_speed"]
        p[kl.P_SFAN_T0] = k["fan_ramp_start"]
        p[kl.P_SFAN_RAMP] = k["fan_ramp"]
        p[kl.P_M_CRAC] = a["design_airflow"]
        p[kl.P_FAN] = a["design_fan_power"]
        p[kl.P_FMIN] = a["min_airflow_fraction"]
        p[kl.P_CF_MAX] = a["coil_max_contact_factor"]
        p[kl.P_ADP] = a["coil_adp_approach"]
        d = self.dehumidifier
        if d is not None:
            p[kl.P_HAS_DH] = 1.0
            p[kl.P_DH_M] = d["airflow"]
            p[kl.P_DH_CF] = d["contact_factor"]
            p[kl.P_DH_TEVAP] = d["evaporator_temperature"]
            p[kl.P_DH_POWER] = d["rated_power"]
            p[kl.P_HUM_CAP] = d["humidifier_capacity"] / 3600.0
            p[kl.P_HUM_POWER] = d["humidifier_power"]
        p[kl.P_CHW_RESET] = pl["chilled_water_reset_offset"]
        p[kl.P_CH_CAP] = ch["capacity"]
        p[kl.P_CH_ETA] = ch["carnot_efficiency"]
        p[kl.P_CH_EVAP_APP] = ch["evaporator_approach"]
        p[kl.P_CH_COND_APP] = ch["condenser_approach"]
        p[kl.P_CH_PLC] = ch["part_load_coefficient"]
        p[kl.P_CH_MIN_LIFT] = ch["min_lift"]
        p[kl.P_CHW_MIN] = ch["chilled_water_min"]
        p[kl.P_CHW_MAX] = ch["chilled_water_max"]
        p[kl.P_CHWP_FLOW] = cp["design_flow"]
        p[kl.P_CHWP_POWER] = cp["design_power"]
        p[kl.P_CHWP_FMIN] = cp["min_flow_fraction"]
        p[kl.P_CWP_FLOW] = cw["design_flow"]
        p[kl.P_CWP_POWER] = cw["design_power"]
        p[kl.P_TW_AIR] = tw["design_airflow"]
        p[kl.P_TW_FAN] = tw["design_fan_power"]
        p[kl.P_TW_NTU] = tw["ntu_design"]
        p[kl.P_TW_NEXP] = tw["ntu_airflow_exponent"]
        p[kl.P_TW_NAT] = tw["natural_draft_fraction"]
        p[kl.P_TW_DRIFT] = tw["drift_fraction"]
        p[kl.P_TW_COC] = tw["cycles_of_concentration"]
        p[kl.P_TW_DEFAULT] = tw["default_fan_speed"]
        p[kl.P_RECIRC] = r["rack_inlet_recirculation"]
        p[kl.P_COIL_CAP] = a["coil_capacity"]
        p[kl.P_SUBDIV] = r["substep_divisor"]
        lp = self.local_loop
        p[kl.P_LOOP_ON] = 1.0 if lp["integration"] == "supervisory" else 0.0
        p[kl.P_LOOP_CV] = 1.0 if lp["controlled_temperature"] == "rack_inlet" else 0.0
        p[kl.P_LOOP_KP] = lp["proportional_gain"]
        p[kl.P_LOOP_TI] = lp["integral_time"]
        p[kl.P_LOOP_UMIN] = lp["min_airflow_fraction"]
        p[kl.P_LOOP_UMAX] = lp["max_airflow_fraction"]
        return p


def parse_scene(doc: Any, source: str = "<scene>") -> Scene:
    """Validate a parsed YAML document; errors name the dotted path of the bad field."""
    if not isinstance(doc, dict) or "building" not in doc:
        raise SceneError(f"{source}: top level must be a mapping with 'building'")
    b = doc["building"]
    p = "building"
    if not isinstance(b, dict):
        raise SceneError(f"{p}: expected a mapping")
    site = b.get("site") or {}
    weather = str(site.get("weather_file", "USA_FL_Tampa.Intl.AP.722110_TMY3.epw"))
    rooms = _list(b, "rooms", p, 1, 1)
    rp = f"{p}.rooms[0]"
    room_node = rooms[0]
    room = _asset(
        {k: v for k, v in room_node.items() if k in ROOM_SCHEMA or k == "name"},
        rp,
        ROOM_SCHEMA,
        ROOM_DEFAULTS,
    )
    sections = {"name", "racks", "acus", "dehumidifiers", "sensors", "local_loop", "workload"}
    extra = sorted(set(room_node) - set(ROOM_SCHEMA) - sections)
    if extra:
        raise SceneError(f"{rp}: unknown field(s) {extra}")
    if room["substep_divisor"] != int(room["substep_divisor"]):
        raise SceneError(f"{rp}.substep_divisor: expected a whole number of sub-steps per sub-step")
    loop = _local_loop(room_node.get("local_loop") or {}, f"{rp}.local_loop")
    try:
        workload = parse_step_load(room_node.get("workload"), f"{rp}.workload")
    except WorkloadError as exc:
        raise SceneError(str(exc)) from None
    racks = _list(room_node, "racks", rp, 1, 1)
    rack = _asset(racks[0], f"{rp}.racks[0]", RACK_SCHEMA, RACK_DEFAULTS)
    if rack["server_peak_power"] < rack["server_idle_power"]:
        raise SceneError(f"{rp}.racks[0].server_peak_power: must be >= server_idle_power")
    sensors = _asset(room_node.get("sensors") or {}, f"{rp}.sensors", SENSOR_SCHEMA, SENSOR_DEFAULTS)
    sensors.pop("name")
    if sensors["measurement_lag"] != int(sensors["measurement_lag"]):
        raise SceneError(f"{rp}.sensors.measurement_lag: expected a whole number of control steps")
    acus = _list(room_node, "acus", rp, 1, 1)
    acu = _asset(acus[0], f"{rp}.acus[0]", ACU_SCHEMA, ACU_DEFAULTS)
    dehums = _list(room_node, "dehumidifiers", rp, 0, 1)
    dehum = _asset(dehums[0], f"{rp}.dehumidifiers[0]", DEHUM_SCHEMA) if dehums else None
    if "plant" not in b:
        raise SceneError(f"{p}.plant: missing")
    pn = b["plant"]
    pp = f"{p}.plant"
    plant = {k: _field(pn, k, pp, PLANT_SCHEMA) for k in PLANT_SCHEMA}
    chiller = _asset(_list(pn, "chillers", pp, 1, 1)[0], f"{pp}.chillers[0]", CHILLER_SCHEMA)
    if chiller["chilled_water_min"] >= chiller["chilled_water_max"]:
        raise SceneError(f"{pp}.chillers[0].chilled_water_min: must be below chilled_water_max")
    pumps = _list(pn, "pumps", pp, 2, 2)
    parsed = [_asset(x, f"{pp}.pumps[{i}]", PUMP_SCHEMA) for i, x in enumerate(pumps)]
    loops = {str(x["loop"]): x for x in parsed}
    if set(loops) != {"chilled", "condenser"}:
        raise SceneError(f"{pp}.pumps: need one pump with loop 'chilled' and one with loop 'condenser'")
    tower = _asset(_list(pn, "towers", pp, 1, 1)[0], f"{pp}.towers[0]", TOWER_SCHEMA)
    return Scene(
        name=str(b.get("name", source)),
        weather_file=weather,
        room=room,
        rack=rack,
        acu=acu,
        dehumidifier=dehum,
        plant=plant,
        chiller=chiller,
        chw_pump=loops["chilled"],
        cw_pump=loops["condenser"],
        tower=tower,
        sensors=sensors,
        local_loop=loop,
        workload=workload,
    )


def _local_loop(node: Any, path: str) -> dict[str, Any]:
    """The room's `local_loop:` section validated (defaults: `LOOP_DEFAULTS`, a direct zone)."""
    loop = _asset(node, path, LOOP_SCHEMA, LOOP_DEFAULTS)
    loop.pop("name")
    for key, allowed in (("integration", INTEGRATIONS), ("controlled_temperature", LOOP_POINTS)):
        if loop[key] not in allowed:
            raise SceneError(f"{path}.{key}: {loop[key]!r} is not one of {list(allowed)}")
    if loop["min_airflow_fraction"] > loop["max_airflow_fraction"]:
        raise SceneError(f"{path}.min_airflow_fraction: must be <= max_airflow_fraction")
    return loop


# Overlay groups -> where the asset sits in a full scene document.
OVERLAY_GROUPS = ("building", "room", "sensors", "rack", "acu", "dehumidifier", "plant", "chiller", "chw_pump",
                  "cw_pump", "tower", "local_loop", "workload")  # fmt: skip


def _overlay_target(doc: dict, group: str, where: str) -> dict:
    b = doc["building"]
    room = b["rooms"][0]
    if group == "building":
        return b
    if group == "room":
        return room
    if group in ("sensors", "local_loop", "workload"):
        return room.setdefault(group, {})
    if group in ("rack", "acu", "dehumidifier"):
        items = room.get(f"{group}s") or []
        if not items:
            raise SceneError(f"{where}: the base scene has no {group}")
        return items[0]
    pl = b["plant"]
    if group == "plant":
        return pl
    if group in ("chw_pump", "cw_pump"):
        loop = "chilled" if group == "chw_pump" else "condenser"
        return next(x for x in pl["pumps"] if x["loop"]["value"] == loop)
    return pl[f"{group}s"][0]


def _base_value(target: dict, key: str, group: str, where: str) -> tuple[float, str]:
    item = target.get(key)
    if isinstance(item, dict) and "value" in item:
        return float(item["value"]), str(item["unit"])
    tables: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
        "rack": (RACK_SCHEMA, RACK_DEFAULTS),
        "sensors": (SENSOR_SCHEMA, SENSOR_DEFAULTS),
        "room": (ROOM_SCHEMA, ROOM_DEFAULTS),
        "acu": (ACU_SCHEMA, ACU_DEFAULTS),
        "local_loop": (LOOP_SCHEMA, LOOP_DEFAULTS),
    }
    schema, defaults = tables.get(group, ({}, {}))
    if key in defaults:
        return defaults[key], schema[key][0]
    raise SceneError(f"{where}: 'scale' needs a value of {key!r} in the base scene")


def apply_overlay(doc: Any, source: str) -> dict:
    """A full scene document from an overlay `{base: zone1, overrides: {group: {field: ...}}}`.

    Groups are `OVERLAY_GROUPS` (room, rack, acu, ...: the asset, not its list position); a field is
    `{value, unit}` (replaces the base value) or `{scale: x}` (x times the base value, unit kept), so a
    variant states "0.6 x nominal airflow" once and follows the nominal scene if that is re-sized.
    """
    if not isinstance(doc, dict) or not isinstance(doc.get("base"), str):
        raise SceneError(f"{source}: an overlay needs 'base: <scene name or path>'")
    unknown = sorted(set(doc) - {"base", "overrides", "variant"})
    if unknown:
        raise SceneError(f"{source}: unknown top-level field(s) {unknown}; expected base, overrides, variant")
    base_name = doc["base"]
    base_path = Path(base_name)
    if not base_path.suffix:
        base_path = SCENE_DIR / f"{base_name}.yaml"
    elif not base_path.is_absolute():
        base_path = Path(source).parent / base_path
    if not base_path.is_file():
        raise SceneError(f"{source}.base: scene {base_name!r} not found")
    base = yaml.safe_load(base_path.read_text())
    if "base" in base:
        raise SceneError(f"{source}.base: {base_name!r} is itself an overlay; point at a full scene")
    out = copy.deepcopy(base)
    overrides = doc.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise SceneError(f"{source}.overrides: expected a mapping of asset groups {list(OVERLAY_GROUPS)}")
    for group, fields in overrides.items():
        where = f"{source}.overrides.{group}"
        if group not in OVERLAY_GROUPS:
            raise SceneError(f"{where}: unknown group; expected one of {list(OVERLAY_GROUPS)}")
        if not isinstance(fields, dict):
            raise SceneError(f"{where}: expected a mapping of fields")
        target = _overlay_target(out, group, where)
        for key, item in fields.items():
            if key == "name":
                target["name"] = str(item)
                continue
            if isinstance(item, dict) and set(item) == {"scale"}:
                try:
                    factor = float(item["scale"])
                except (TypeError, ValueError):
                    raise SceneError(f"{where}.{key}.scale: {item['scale']!r} is not a number") from None
                value, unit = _base_value(target, key, group, f"{where}.{key}")
                target[key] = {"value": value * factor, "unit": unit}
            elif isinstance(item, dict) and "value" in item and "unit" in item:
                target[key] = dict(item)
            else:
                raise SceneError(
                    f"{where}.{key}: expected {{value, unit}} or {{scale: factor}}, got {item!r}"
                )
    return out


def load_scene_doc(path: Path) -> dict:
    """The full scene document of a scene or overlay file (overlays resolved)."""
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SceneError(f"{path}: invalid YAML: {exc}") from None
    if isinstance(doc, dict) and "base" in doc:
        doc = apply_overlay(doc, str(path))
    return doc


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name (`zone1`, `zone2`, `variants/z1-lowflow`) or a YAML file by path.

    A file with `base:` is an overlay on a full scene (see `apply_overlay`).
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENE_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))
        raise SceneError(f"scene {name_or_path!r} not found (shipped scenes: {shipped})")
    return parse_scene(load_scene_doc(path), str(path))
