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


class FamilyOut(BaseModel):
    family: str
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
