"""The plant-context contract (policy_artefact.plant_context) and the committed artefacts that use it."""

from __future__ import annotations

from pathlib import Path

import pytest

from plant.identify.parameters import mu_of_scene
from plant.scene import load_scene
from plant.spec import get_family
from plant.variants import variant_scene, variants
from policy_artefact import load_artefact
from policy_artefact.manifest import Observation
from policy_artefact.plant_context import (
    AIRFLOW,
    SENSITIVITY,
    clipped,
    context_map,
    context_name,
    nominal_value,
)

MODELS = Path(__file__).resolve().parents[2] / "models"
ENTRY = Observation.model_validate(
    {"name": "plant_airflow_per_it_kw", "unit": "kg/s/kW", "low": 0.1, "high": 0.5,
     "plant_parameter": AIRFLOW, "nominal_design_airflow": 25.0}
)  # fmt: skip
IT_POWER = Observation(name="it_power", unit="kW", low=0.0, high=250.0)


def test_contract_rules() -> None:
    assert context_name(AIRFLOW) == "plant_airflow_per_it_kw"
    assert context_map([ENTRY, IT_POWER]) == {"plant_airflow_per_it_kw": AIRFLOW}
    assert nominal_value(ENTRY, 125.0) == pytest.approx(0.2)  # 25 kg/s over 125 kW
    assert clipped(ENTRY, 0.05) == 0.1 and clipped(ENTRY, 0.9) == 0.5 and clipped(ENTRY, 0.3) == 0.3
    with pytest.raises(ValueError, match="no nominal rule"):
        nominal_value(IT_POWER, 125.0)
    with pytest.raises(ValueError, match=r"plant_parameter='thermal_capacity' is not one of"):
        Observation.model_validate({**ENTRY.as_json(), "plant_parameter": "thermal_capacity"})
    # the inlet sensitivity does not scale with the servers: the nominal plant's own value at any load
    sens = Observation.model_validate(
        {"name": "plant_inlet_sensitivity", "unit": "%/K", "low": 0.0, "high": 6.5,
         "plant_parameter": SENSITIVITY, "nominal_value": 0.0}
    )  # fmt: skip
    assert context_name(SENSITIVITY) == "plant_inlet_sensitivity"
    assert nominal_value(sens, 125.0) == 0.0 == nominal_value(sens, 40.0)
    assert clipped(sens, 9.0) == 6.5


def test_manifest_refuses_a_context_nominal_rule_that_is_missing_or_outside_its_range(tmp_path: Path) -> None:
    """A sensitivity input needs its nominal value, inside the trained range; the error names the field."""
    import json

    from artefact_fixtures import make_test_artefact

    from policy_artefact import ArtefactError
    from policy_artefact.validation import validate_manifest

    fam = get_family("a").as_dict()
    make_test_artefact(
        tmp_path / "a",
        fam,
        hidden=(8,),
        hyper_hidden=(8,),
        plant_context={AIRFLOW: (0.1, 0.5), SENSITIVITY: (0.0, 6.5)},
    )
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    validate_manifest(manifest)
    entry = next(o for o in manifest["observations"] if o["name"] == "plant_inlet_sensitivity")
    entry["nominal_value"] = 8.0
    with pytest.raises(ArtefactError, match=r"plant_inlet_sensitivity.nominal_value=8 must lie in"):
        validate_manifest(manifest)
    del entry["nominal_value"]
    with pytest.raises(ArtefactError, match=r"plant_inlet_sensitivity\.nominal_value"):
        validate_manifest(manifest)


# family c stays on its artefact without plant context: rebuilt with it, its objective gap to the MPC on the
# nominal plant was +3.06 % (the bar is 3 %; without: +1.97 %), docs/offline.md
CONTEXT_FAMILIES = ("a", "b", "d", "e")


def test_family_c_artefact_reads_no_plant_context() -> None:
    assert load_artefact(MODELS / "c").plant_context == {}


@pytest.mark.parametrize("family", CONTEXT_FAMILIES)
def test_committed_artefact_reads_the_plant_and_covers_its_held_out_variants(family: str) -> None:
    """Each committed artefact observes the airflow per kW; its nominal rule is its own scene's design
    airflow, and every plant of the family, held-out ones included, lies inside the trained range (the
    service's input is then never clipped on them)."""
    art = load_artefact(MODELS / family)
    assert art.plant_context == {"plant_airflow_per_it_kw": AIRFLOW}
    entry = next(o for o in art.manifest.observations if o.name == "plant_airflow_per_it_kw")
    fam = get_family(family)
    assert entry.nominal_design_airflow == load_scene(fam.scene).acu["design_airflow"]
    lo, hi = art.context_bounds[AIRFLOW]
    units = (fam.mu[0].low, fam.mu[0].high)
    for v in variants():
        if family not in v.families:
            continue
        for n in units:
            x = mu_of_scene(variant_scene(v.name, family), n).airflow_per_it_kw
            assert lo - 1e-9 <= x <= hi + 1e-9, (v.name, n, x, (lo, hi))
