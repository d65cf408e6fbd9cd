"""Scenario files (YAML): zones with their initial specs and timed events.

```yaml
name: paper-40-day
days: 40                      # simulated days
seed: 0                       # workload seed (weather starts on `start_day`)
start_day: 160                # day of the year of the first step
zones:
  - {id: dc1-zone1, family: a, mu: {server_units: 110}, psi: {temperature_setpoint: 23.0}}
  - {id: dc1-zone2, family: a, variant: z1-airflow-low, mu: {server_units: 120}, psi: {temperature_setpoint: 24},
     meters: [crac_fan_power]}
events:
  - {day: 14, type: sla_change, zone: dc1-zone1, psi: {temperature_setpoint: 25.0}, reason: "..."}
  - {day: 28, type: server_installation, zone: dc1-zone1, mu: {server_units: 140}}
  - {day: 20, type: sensor_fault, zone: dc1-zone1, hours: 3, field: zone_air_temperature, mode: missing}
  - {day: 30, type: service_restart}
  - {day: 35, type: network_outage, hours: 2}
```
A zone's optional `variant` runs it on a shipped plant variant (`plant.variants()`) instead of the
family's nominal scene. Its optional `meters` names plant meters the BMS posts with each telemetry sample
beyond the standard points (`METERED_POINTS`: `crac_fan_power`, the cooling unit's fan power over the step
just ended, kW, as a site with metered fan drives would; the service's mu estimate then measures the fan heat
instead of assuming it). Event types: `sla_change` (an operator posts a new psi through the specs endpoint), `server_installation`
(mu changes in the plant only; the service must notice it from telemetry), `sensor_fault` (a reading goes
`missing`, `stuck` at its last value or `implausible` for `hours`, or the gateway sends `stale` readings two
hours old), `service_restart` (the runner restarts
the service process; the emulator rides it out with retries), `network_outage` (for `hours` the BMS cannot
reach the service: it holds the last setpoints until their `valid_until`, then runs its local fallback law;
`plant.bms.failsafe`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from plant.spec import SpecError, get_family
from plant.variants import variant_scene

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
EVENT_TYPES = ("sla_change", "server_installation", "sensor_fault", "service_restart", "network_outage")
PLANT_WIDE = ("service_restart", "network_outage")  # events without a zone
FAULT_MODES = ("missing", "stuck", "implausible", "stale")
STEPS_PER_DAY = 96
METERED_POINTS = ("crac_fan_power",)  # optional meters a zone's BMS may post (plant output names, kW)


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file, the path and the field."""


@dataclass(frozen=True)
class ZoneScenario:
    id: str
    family: str
    mu: dict[str, float]
    psi: dict[str, float]
    variant: str | None = None  # a plant variant (plant.variants()); None = the family's nominal scene
    meters: tuple[str, ...] = ()  # METERED_POINTS this zone's BMS posts with its telemetry


@dataclass(frozen=True)
class Event:
    step: int  # control step at which the event happens (before that step's observation)
    type: Literal["sla_change", "server_installation", "sensor_fault", "service_restart", "network_outage"]
    zone: str | None = None
    mu: dict[str, float] | None = None
    psi: dict[str, float] | None = None
    reason: str = ""
    field: str | None = None
    mode: str = "missing"
    steps: int = 0  # duration (sensor faults)

    @property
    def day(self) -> float:
        return self.step / STEPS_PER_DAY

    def label(self) -> str:
        """Short human label, e.g. `day 14 zone1 SLA 23 C` or `day 28 zone1 servers 145`."""
        psi = self.psi or {}
        sla = " ".join(
            f"{v:g}{' C' if 'temperature' in k else ' %RH'}" for k, v in psi.items() if k.endswith("setpoint")
        )
        what = {
            "sla_change": f"SLA {sla}",
            "server_installation": f"servers {(self.mu or {}).get('server_units', 0):g}",
            "sensor_fault": f"sensor fault {self.field} {self.mode} {self.steps / 4:g} h",
            "service_restart": "service restart",
            "network_outage": f"network outage {self.steps / 4:g} h",
        }[self.type]
        return f"day {self.day:g} {self.zone or ''} {what}".replace("  ", " ")


@dataclass(frozen=True)
class Scenario:
    name: str
    days: float
    seed: int
    start_day: int
    zones: tuple[ZoneScenario, ...]
    events: tuple[Event, ...] = field(default_factory=tuple)
    description: str = ""

    @property
    def steps(self) -> int:
        return round(self.days * STEPS_PER_DAY)

    def zone(self, zone_id: str) -> ZoneScenario:
        return next(z for z in self.zones if z.id == zone_id)


def _req(node: dict, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if key not in node:
        raise ScenarioError(f"{where}: missing field {key!r}")
    value = node[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise ScenarioError(f"{where}.{key}: expected {names}, got {value!r}")
    return value


def _params(node: Any, where: str) -> dict[str, float]:
    if not isinstance(node, dict) or not node:
        raise ScenarioError(f"{where}: expected a mapping of names to numbers, got {node!r}")
    out = {}
    for k, v in node.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ScenarioError(f"{where}.{k}: expected a number, got {v!r}")
        out[str(k)] = float(v)
    return out


def _meters(node: Any, where: str) -> tuple[str, ...]:
    if node is None:
        return ()
    if not isinstance(node, list) or not all(isinstance(m, str) for m in node):
        raise ScenarioError(
            f"{where}: expected a list of meter names from {list(METERED_POINTS)}, got {node!r}"
        )
    unknown = [m for m in node if m not in METERED_POINTS]
    if unknown:
        raise ScenarioError(f"{where}: unknown meter(s) {unknown}; known: {list(METERED_POINTS)}")
    if len(set(node)) != len(node):
        raise ScenarioError(f"{where}: a meter is named twice in {node}")
    return tuple(node)


def parse_scenario(doc: Any, source: str = "<scenario>") -> Scenario:
    """Validate a parsed YAML document; errors name `source`, the path and the field."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"{source}: expected a mapping at the top level")
    name = str(doc.get("name", Path(source).stem))
    days = float(_req(doc, "days", source, (int, float)))
    if not 0 < days <= 400:
        raise ScenarioError(f"{source}.days: expected 0 < days <= 400, got {days}")
    seed = int(doc.get("seed", 0))
    start_day = int(doc.get("start_day", 160))
    if not 0 <= start_day < 365:
        raise ScenarioError(f"{source}.start_day: expected 0..364, got {start_day}")
    zones_doc = _req(doc, "zones", source, list)
    if not zones_doc:
        raise ScenarioError(f"{source}.zones: at least one zone is needed")
    zones = []
    for i, z in enumerate(zones_doc):
        where = f"{source}.zones[{i}]"
        if not isinstance(z, dict):
            raise ScenarioError(f"{where}: expected a mapping")
        zid = str(_req(z, "id", where, str))
        family = str(_req(z, "family", where, str))
        try:
            fs = get_family(family)
            mu = fs.parse_mu(_params(_req(z, "mu", where, dict), f"{where}.mu"))
            psi = fs.parse_psi(_params(_req(z, "psi", where, dict), f"{where}.psi"))
            variant = None if z.get("variant") is None else str(_req(z, "variant", where, str))
            if variant is not None:
                variant_scene(variant, fs.name)  # SpecError: unknown variant or not for this family
        except SpecError as exc:
            raise ScenarioError(f"{where}: {exc}") from exc
        zones.append(ZoneScenario(zid, family, mu, psi, variant, _meters(z.get("meters"), f"{where}.meters")))
    ids = [z.id for z in zones]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{source}.zones: zone ids must be unique, got {ids}")
    events = []
    for i, e in enumerate(doc.get("events") or []):
        where = f"{source}.events[{i}]"
        if not isinstance(e, dict):
            raise ScenarioError(f"{where}: expected a mapping")
        etype = _req(e, "type", where, str)
        if etype not in EVENT_TYPES:
            raise ScenarioError(f"{where}.type: expected one of {EVENT_TYPES}, got {etype!r}")
        day = float(_req(e, "day", where, (int, float)))
        if not 0 <= day < days:
            raise ScenarioError(f"{where}.day: expected 0 <= day < {days:g} (the scenario length), got {day}")
        step = round(day * STEPS_PER_DAY)
        zone = e.get("zone")
        if etype not in PLANT_WIDE and zone not in ids:
            raise ScenarioError(f"{where}.zone: expected one of {ids}, got {zone!r}")
        kw: dict[str, Any] = {"reason": str(e.get("reason", ""))}
        zone_fs = get_family(next(z.family for z in zones if z.id == zone)) if zone in ids else None
        try:
            if etype == "sla_change":
                assert zone_fs is not None
                kw["psi"] = zone_fs.parse_psi(_params(_req(e, "psi", where, dict), f"{where}.psi"))
            elif etype == "server_installation":
                assert zone_fs is not None
                kw["mu"] = zone_fs.parse_mu(_params(_req(e, "mu", where, dict), f"{where}.mu"))
        except SpecError as exc:
            raise ScenarioError(f"{where}: {exc}") from exc
        if etype == "network_outage":
            hours = float(_req(e, "hours", where, (int, float)))
            if hours <= 0:
                raise ScenarioError(f"{where}.hours: expected a positive duration, got {hours}")
            kw.update(steps=max(1, round(hours * 4)))
        if etype == "sensor_fault":
            assert zone_fs is not None
            mode = str(e.get("mode", "missing"))
            fld = (
                _req(e, "field", where, str) if mode != "stale" else str(e.get("field", zone_fs.obs_names[0]))
            )
            if fld not in zone_fs.obs_names:
                raise ScenarioError(
                    f"{where}.field: expected an observation of family {zone_fs.name}: {zone_fs.obs_names}"
                )
            mode = str(e.get("mode", "missing"))
            if mode not in FAULT_MODES:
                raise ScenarioError(f"{where}.mode: expected one of {FAULT_MODES}, got {mode!r}")
            hours = float(_req(e, "hours", where, (int, float)))
            if hours <= 0:
                raise ScenarioError(f"{where}.hours: expected a positive duration, got {hours}")
            kw.update(field=fld, mode=mode, steps=max(1, round(hours * 4)))
        events.append(Event(step=step, type=etype, zone=zone, **kw))
    events.sort(key=lambda ev: ev.step)
    return Scenario(name, days, seed, start_day, tuple(zones), tuple(events), str(doc.get("description", "")))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (`paper-40-day`) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
        raise ScenarioError(f"scenario {str(name_or_path)!r} not found; shipped scenarios: {shipped}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from exc
    return parse_scenario(doc, str(path))
