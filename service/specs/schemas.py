from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field

from service.schemas import FiniteFloat, StrictModel, Units, VarName


class SpecCreate(StrictModel):
    family: str | None = Field(
        None, max_length=32, description="optional guard: refused unless it is the zone's family"
    )
    mu: dict[VarName, FiniteFloat] | None = Field(
        None,
        description="dynamics parameters by name (e.g. server_units); omitted: the zone's telemetry "
        "estimate, else the active spec's mu",
        examples=[{"server_units": 120}],
    )
    psi: dict[VarName, FiniteFloat] | None = Field(
        None,
        description="SLA parameters by name (e.g. temperature_setpoint); omitted: keep the active psi",
        examples=[{"temperature_setpoint": 24.0}],
    )
    units: Units = None
    reason: str = Field("", max_length=500, description="why (kept in the registry)")
    allow_extrapolation: bool = Field(
        False, description="accept a spec outside the trained envelope; the revision is then flagged"
    )


class SpecOut(BaseModel):
    spec_id: int
    zone_id: str
    revision: int = Field(description="per-zone revision number, 1, 2, …")
    family: str
    mu: dict[str, float]
    psi: dict[str, float]
    source: Literal["operator", "telemetry"]
    actor: str
    reason: str
    created_at: datetime
    inside_envelope: bool
    extrapolated: bool
    envelope_violations: list[str]
    policy_id: str
    generation_us: float = Field(description="hypernetwork forward time for this revision (µs)")
    active: bool


class SpecList(BaseModel):
    specs: list[SpecOut]
    next_before: int | None = Field(None, description="pass as ?before= for the next (older) page")
