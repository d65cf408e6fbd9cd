from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field


class VarOut(BaseModel):
    name: str
    unit: str
    low: float
    high: float
    description: str = Field("", description="what the variable is (from the artefact's manifest)")


class ActionVarOut(VarOut):
    conservative: float


class SiteOut(BaseModel):
    """A site artefact's provenance: the site and the calibrated scene it was trained on."""

    site: str = Field(description="the site id (the part of the family id after '@')")
    scene_file: str = Field(description="the calibrated scene YAML inside the artefact (pinned)")
    scene_sha256: str


class FamilyOut(BaseModel):
    family: str = Field(
        description="the family id: a task family (a..e) or a site artefact's '<base>@<site>' (exact, "
        "case-sensitive)",
        examples=["a", "a@site-x"],
    )
    base_family: str = Field(
        description="the task family the artefact controls (its own id, or a site artefact's base)"
    )
    site: SiteOut | None = Field(None, description="only for a site artefact (trained on one site's scene)")
    title: str
    objective: str = Field("", description="what the family's policies minimise (operator objective)")
    artefact_version: str
    artefact_hash: str
    created_at: str
    observations: list[VarOut] = Field(
        description="in the policy's input order (the downloaded weights' metadata lists the same order): a "
        "client that runs the weights itself builds its input vector in this order"
    )
    actions: list[ActionVarOut]
    mu: list[VarOut]
    psi: list[VarOut]
    sla: dict[str, float]
    main_policy: dict[str, Any]
    mu_estimator: dict[str, Any] | None = None
    evaluation: dict[str, Any]


class FamilyList(BaseModel):
    families: list[FamilyOut]
    errors: dict[str, str]


class Point(BaseModel):
    """One BMS point of a family: what a BMS integrator maps to a BACnet (or Modbus, OPC UA) object."""

    name: str = Field(description="the name in the REST contract (observation, setpoint or meter)")
    section: Literal["observation", "setpoint", "meter"]
    direction: Literal["read", "write"] = Field(
        description="read: the BMS reads it from the plant and sends it; write: the BMS writes the "
        "service's value to the plant"
    )
    unit: str
    min: float | None
    max: float | None
    required: bool = Field(description="the action request must carry it (else derived or optional)")
    description: str
    bacnet_object_type: str = Field(description="suggested BACnet object type")
    bacnet_units: str = Field(description="suggested BACnet engineering units")
    conservative: float | None = Field(None, description="setpoints: the fallback's safe value")


class PointList(BaseModel):
    family: str
    artefact_version: str
    points: list[Point]
