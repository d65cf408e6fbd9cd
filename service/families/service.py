"""The artefact registry held by the app, and the family views."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from policy_artefact import Artefact
from policy_artefact.manifest import Var
from policy_artefact.previous_action import SUPPLY_READING, SUPPLY_SETPOINT
from service.actions.inputs import optional_observations
from service.actions.safety import RECENT_STEPS
from service.errors import NotFoundError, UnavailableError
from service.families.repository import discover
from service.families.schemas import ActionVarOut, FamilyList, FamilyOut, SiteOut, VarOut
from service.units import bacnet_units


class ArtefactRegistry:
    def __init__(
        self,
        artefacts: dict[str, Artefact],
        errors: dict[str, str] | None = None,
        reasons: dict[str, str] | None = None,
    ) -> None:
        self.artefacts = artefacts
        self.errors = errors or {}  # refused folder -> message
        self.reasons = reasons or {}  # refused folder -> reason (service.families.repository.REFUSAL_REASONS)

    @classmethod
    def from_dir(cls, models_dir: Path, pins: Path | None = None, verify: bool = True) -> ArtefactRegistry:
        found = discover(models_dir, pins, verify)
        return cls(found.artefacts, found.errors, found.reasons)

    def get(self, family: str) -> Artefact:
        """The artefact of the family id ``family`` (exact: ids are case-sensitive, unlike zone ids)."""
        art = self.artefacts.get(family)
        if art is None:
            close = [f for f in self.artefacts if f.lower() == family.lower()]
            hint = f" (family ids are case-sensitive: did you mean {close[0]!r}?)" if close else ""
            raise NotFoundError(
                f"family {family!r} has no loaded artefact{hint}; loaded families: {sorted(self.artefacts)}",
                "family",
            )
        return art

    def for_zone(self, family: str) -> Artefact:
        art = self.artefacts.get(family)
        if art is None:
            raise UnavailableError(
                f"the artefact of family {family!r} is not loaded in this service", "family"
            )
        return art


def family_view(art: Artefact) -> FamilyOut:
    m = art.manifest
    site = m.site
    return FamilyOut(
        family=art.family,
        base_family=art.base_family,
        site=SiteOut(site=site.site, scene_file=site.scene_file, scene_sha256=site.scene_sha256 or "")
        if site
        else None,
        title=m.title,
        objective=m.operator_objective,
        artefact_version=art.artefact_version,
        artefact_hash=art.version_hash,
        created_at=m.created_at,
        observations=[VarOut(**_var(v)) for v in m.observations],
        actions=[ActionVarOut(**_var(v), conservative=v.conservative) for v in m.actions],
        mu=[VarOut(**_var(v)) for v in m.mu],
        psi=[VarOut(**_var(v)) for v in m.psi],
        sla=m.sla.as_json(),
        main_policy={**m.main_policy.as_json(), "n_params": art.spec.n_params},
        mu_estimator=m.mu_estimator.as_json() if m.mu_estimator else None,
        evaluation=m.evaluation.as_json(),
    )


def family_list(registry: ArtefactRegistry) -> FamilyList:
    return FamilyList(
        families=[family_view(a) for _, a in sorted(registry.artefacts.items())], errors=registry.errors
    )


def _var(v: Var) -> dict[str, Any]:
    return {"name": v.name, "unit": v.unit, "low": v.low, "high": v.high, "description": v.description}


# observations a BMS does not measure: the service derives them, or a default stands in (actions/inputs.py)
DERIVED = {
    "time_of_day_sin": "optional: derived from the step timestamp in the zone's time zone",
    "time_of_day_cos": "optional: derived from the step timestamp in the zone's time zone",
    "workload_next": "optional: defaults to workload_utilisation (no scheduler forecast)",
}


def derived_note(art: Artefact, name: str) -> str | None:
    """How the service fills observation ``name`` when a request leaves it out (None: the client must send
    it)."""
    if name in art.plant_context:
        return (
            "optional: the unit's design airflow over the IT design load if known; else the zone's online "
            "estimate once identified (mu_vector), else the artefact's nominal plant at the zone's IT load"
        )
    action = art.previous_actions.get(name)
    if action is None:
        return DERIVED.get(name)
    initial = f"the {SUPPLY_READING} reading" if action == SUPPLY_SETPOINT else "the middle of its range"
    return (
        f"optional: the active {action} read back from the plant; else the value the service last served "
        f"this zone (within {RECENT_STEPS} control steps), else {initial}"
    )


METERS = (
    ("hvac_power", "kW", "cooling electrical power (optional; PUE and HVAC energy KPIs)"),
    ("water", "L", "water consumed over the last step (optional; WUE and water KPIs)"),
)


def points(art: Artefact) -> list[dict[str, Any]]:
    """The family's BMS point list: observations to read, setpoints to write, meters to read.

    Suggested BACnet types: a measured reading is an Analog Input, a derived or scheduled value an
    Analog Value, a temperature or pressure setpoint an Analog Value (written to the controller's
    setpoint), a direct actuator command (fan speed, airflow, dehumidifier stage) an Analog Output.
    """
    m = art.manifest
    out, optional = [], optional_observations(art)
    for v in m.observations:
        name = v.name
        note = derived_note(art, name)
        scheduled = note is not None or name.startswith("workload_")
        out.append({
            "name": name, "section": "observation", "direction": "read", "unit": v.unit,
            "min": v.low, "max": v.high, "required": name not in optional,
            "description": v.description + (f" ({note})" if note else ""),
            "bacnet_object_type": "analog-value" if scheduled else "analog-input",
            "bacnet_units": bacnet_units(v.unit),
        })  # fmt: skip
    for a in m.actions:
        name = a.name
        out.append({
            "name": name, "section": "setpoint", "direction": "write", "unit": a.unit,
            "min": a.low, "max": a.high, "required": True,
            "description": a.description,
            "bacnet_object_type": "analog-value" if name.endswith("_setpoint") else "analog-output",
            "bacnet_units": bacnet_units(a.unit), "conservative": a.conservative,
        })  # fmt: skip
    for name, unit, text in METERS:
        out.append({
            "name": f"meters.{name}", "section": "meter", "direction": "read", "unit": unit, "min": 0.0,
            "max": None, "required": False, "description": text, "bacnet_object_type": "analog-input",
            "bacnet_units": bacnet_units(unit),
        })  # fmt: skip
    return out


POINT_COLUMNS = ("name", "section", "direction", "unit", "min", "max", "required", "description",
                 "bacnet_object_type", "bacnet_units", "conservative")  # fmt: skip


def points_csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=POINT_COLUMNS, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    w.writerows([{k: ("" if r.get(k) is None else r[k]) for k in POINT_COLUMNS} for r in rows])
    return buf.getvalue()
