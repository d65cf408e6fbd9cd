"""Scene loading and validation: good files load, bad ones name the path and field."""

from __future__ import annotations

import copy

import pytest
import yaml

from plant.scene import SCENE_DIR, SceneError, load_scene, parse_scene


def _doc() -> dict:
    return yaml.safe_load((SCENE_DIR / "zone2.yaml").read_text())


def test_shipped_scenes_load_with_units() -> None:
    z1, z2 = load_scene("zone1"), load_scene("zone2")
    assert z1.dehumidifier is None and z2.dehumidifier is not None
    assert z1.server_units == pytest.approx(120.0)
    assert z2.room["outdoor_air_flow"] > z1.room["outdoor_air_flow"]
    assert z1.params().shape == z2.params().shape


def test_variant_rescales_servers_per_rack() -> None:
    z = load_scene("zone1").with_servers(150)
    assert z.server_units == pytest.approx(150.0)
    assert z.rack["servers_per_rack"] == pytest.approx(15.0)


@pytest.mark.parametrize(
    ("mutate", "fragment"),
    [
        (lambda d: d["building"]["rooms"][0]["acus"][0].update(design_airflow={"value": 25, "unit": "m3/s"}),
         "building.rooms[0].acus[0].design_airflow: unit 'm3/s' is not the expected 'kg/s'"),
        (lambda d: d["building"]["rooms"][0]["acus"][0].pop("design_fan_power"),
         "building.rooms[0].acus[0].design_fan_power: missing"),
        (lambda d: d["building"]["plant"]["towers"][0].update(ntu_design={"value": -1, "unit": "1"}),
         "building.plant.towers[0].ntu_design: value -1 1 outside the physical range"),
        (lambda d: d["building"]["rooms"][0]["racks"][0].update(colour={"value": 1, "unit": "1"}),
         "building.rooms[0].racks[0]: unknown field(s) ['colour']"),
        (lambda d: d["building"]["plant"]["chillers"][0].update(capacity={"value": "big", "unit": "kW"}),
         "building.plant.chillers[0].capacity: value 'big' is not a number"),
        (lambda d: d["building"]["plant"]["pumps"][1]["loop"].update(value="chilled"),
         "building.plant.pumps: need one pump with loop 'chilled'"),
    ],
)  # fmt: skip
def test_bad_scene_names_path_and_field(mutate, fragment: str) -> None:
    doc = copy.deepcopy(_doc())
    mutate(doc)
    with pytest.raises(SceneError) as err:
        parse_scene(doc)
    assert fragment in str(err.value)


def test_missing_scene_lists_shipped(tmp_path) -> None:
    with pytest.raises(SceneError, match="zone1"):
        load_scene("nowhere")
    bad = tmp_path / "bad.yaml"
    bad.write_text("building: [unclosed")
    with pytest.raises(SceneError, match="invalid YAML"):
        load_scene(bad)
