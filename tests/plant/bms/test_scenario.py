"""Scenario files: the shipped ones load; bad files are refused with the path and field named."""

from __future__ import annotations

import pytest
import yaml

from plant.bms.scenario import SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario

BASE = {
    "days": 2,
    "zones": [{"id": "z1", "family": "a", "mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}}],
}


@pytest.mark.parametrize("path", sorted(SCENARIO_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_scenarios_load(path) -> None:
    sc = load_scenario(path)
    assert sc.steps == round(sc.days * 96) and sc.zones
    assert [e.step for e in sc.events] == sorted(e.step for e in sc.events)


def test_shipped_scenarios_cover_every_family_and_event() -> None:
    scs = [load_scenario(p) for p in SCENARIO_DIR.glob("*.yaml")]
    assert {z.family for sc in scs for z in sc.zones} == set("abcde")
    assert {e.type for sc in scs for e in sc.events} == {
        "sla_change", "server_installation", "sensor_fault", "service_restart", "network_outage"
    }  # fmt: skip


def test_paper_scenario_matches_the_paper() -> None:
    sc = load_scenario("paper-40-day")
    assert sc.days == 40 and [z.family for z in sc.zones] == ["a"]
    assert [(e.day, e.type) for e in sc.events] == [(14, "sla_change"), (28, "server_installation")]


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"days": 0}, r"\.days: expected 0 < days"),
        ({"zones": []}, r"\.zones: at least one zone"),
        ({"zones": [{**BASE["zones"][0], "family": "x"}]}, r"zones\[0\]: .*unknown family|zones\[0\]"),
        ({"zones": [{**BASE["zones"][0], "mu": {"server_units": 400}}]}, r"zones\[0\]: .*server_units=400"),
        ({"zones": [{**BASE["zones"][0], "psi": {"temperature_setpoint": "hot"}}]}, r"psi\.temperature_setpoint: expected a number"),
        ({"events": [{"day": 1, "type": "earthquake", "zone": "z1"}]}, r"events\[0\]\.type: expected one of"),
        ({"events": [{"day": 5, "type": "sla_change", "zone": "z1", "psi": {"temperature_setpoint": 23}}]}, r"events\[0\]\.day"),
        ({"events": [{"day": 1, "type": "sla_change", "zone": "nope", "psi": {}}]}, r"events\[0\]\.zone: expected one of \['z1'\]"),
        ({"events": [{"day": 1, "type": "sensor_fault", "zone": "z1", "field": "x", "hours": 1}]}, r"events\[0\]\.field"),
        ({"events": [{"day": 1, "type": "sensor_fault", "zone": "z1", "field": "it_power", "hours": 1, "mode": "odd"}]}, r"events\[0\]\.mode"),
        ({"zones": [{**BASE["zones"][0], "meters": ["water_meter"]}]}, r"zones\[0\]\.meters: unknown meter\(s\) \['water_meter'\]; known: \['crac_fan_power'\]"),
        ({"zones": [{**BASE["zones"][0], "meters": "crac_fan_power"}]}, r"zones\[0\]\.meters: expected a list"),
        ({"zones": [{**BASE["zones"][0], "meters": ["crac_fan_power", "crac_fan_power"]}]}, r"zones\[0\]\.meters: a meter is named twice"),
    ],
)  # fmt: skip
def test_bad_scenarios_name_the_field(patch: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_scenario({**BASE, **patch}, "bad.yaml")


def test_unknown_scenario_lists_shipped(tmp_path) -> None:
    with pytest.raises(ScenarioError, match="paper-40-day"):
        load_scenario("no-such-scenario")
    bad = tmp_path / "broken.yaml"
    bad.write_text("days: [1,\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)
    ok = tmp_path / "ok.yaml"
    ok.write_text(yaml.safe_dump(BASE))
    assert load_scenario(ok).name == "ok"


def test_a_zone_may_name_its_meters() -> None:
    zones = [BASE["zones"][0], {**BASE["zones"][0], "id": "z2", "meters": ["crac_fan_power"]}]
    sc = parse_scenario({**BASE, "zones": zones}, "meters.yaml")
    assert [z.meters for z in sc.zones] == [(), ("crac_fan_power",)]
