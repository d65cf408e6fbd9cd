"""SimReady scene files: `Building -> Rooms | Plant -> Racks, ACUs, Dehumidifiers | Chillers, Pumps, Towers`.

A scene is YAML in which every asset parameter is `{value, unit}`. `load_scene` validates names, units and
physical ranges and reports the dotted path of the first bad field. `Scene.params()` flattens the scene into
the float64 vector the simulator kernel reads (indices in `plant.physics`). Scene variants (mu) are made by
`Scene.with_servers(n)`, which rescales servers per rack.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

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
}
RACK_SCHEMA = {
    "count": ("racks", 1.0, 1000.0),
    "servers_per_rack": ("servers", 0.0, 100.0),
    "server_idle_power": ("kW", 0.0, 20.0),
    "server_peak_power": ("kW", 0.01, 40.0),
}
ACU_SCHEMA = {
    "design_airflow": ("kg/s", 0.5, 500.0),
    "design_fan_power": ("kW", 0.1, 500.0),
    "min_airflow_fraction": ("1", 0.05, 1.0),
    "coil_max_contact_factor": ("1", 0.3, 0.99),
    "coil_adp_approach": ("K", 0.0, 10.0),
}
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


def _asset(node: Any, path: str, schema: dict) -> dict[str, Any]:
    if not isinstance(node, dict):
        raise SceneError(f"{path}: expected a mapping of parameters, got {type(node).__name__}")
    unknown = sorted(set(node) - set(schema) - {"name"})
    if unknown:
        raise SceneError(f"{path}: unknown field(s) {unknown}; valid fields are {sorted(schema)}")
    out = {k: _field(node, k, path, schema) for k in schema}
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

    @property
    def server_units(self) -> float:
        return float(self.rack["count"] * self.rack["servers_per_rack"])

    def with_servers(self, n: float) -> Scene:
        """Scene variant with `n` installed server units spread over the same racks (mu)."""
        rack = dict(self.rack, servers_per_rack=float(n) / self.rack["count"])
        return replace(self, rack=rack)

    def params(self) -> np.ndarray:
        """Flatten into the kernel parameter vector (see plant.physics.P_* indices)."""
        from plant import physics

        return physics.params_from_scene(self)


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
    room = _asset({k: v for k, v in room_node.items() if k in ROOM_SCHEMA or k == "name"}, rp, ROOM_SCHEMA)
    extra = sorted(set(room_node) - set(ROOM_SCHEMA) - {"name", "racks", "acus", "dehumidifiers"})
    if extra:
        raise SceneError(f"{rp}: unknown field(s) {extra}")
    racks = _list(room_node, "racks", rp, 1, 1)
    rack = _asset(racks[0], f"{rp}.racks[0]", RACK_SCHEMA)
    if rack["server_peak_power"] < rack["server_idle_power"]:
        raise SceneError(f"{rp}.racks[0].server_peak_power: must be >= server_idle_power")
    acus = _list(room_node, "acus", rp, 1, 1)
    acu = _asset(acus[0], f"{rp}.acus[0]", ACU_SCHEMA)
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
    )


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name (`zone1`, `zone2`) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENE_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))
        raise SceneError(f"scene {name_or_path!r} not found (shipped scenes: {shipped})")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SceneError(f"{path}: invalid YAML: {exc}") from None
    return parse_scene(doc, str(path))
