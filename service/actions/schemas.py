from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from service.schemas import NonNegativeFloat, StrictModel, VarName
from service.timestamps import Timestamp

# Observation values may be null (sensor fault) or non-finite; the safety layer decides what that means.
Reading = Annotated[float, Field(strict=True, allow_inf_nan=True)] | None


class Meters(StrictModel):
    hvac_power: NonNegativeFloat | None = Field(None, description="cooling electrical power, kW")
    water: NonNegativeFloat | None = Field(None, description="water consumed over the last step, L")


class ActionRequest(StrictModel):
    timestamp: Timestamp = Field(description="observation time")
    observation: dict[VarName, Reading] = Field(
        description="every observation of the family by name, physical units (see /v1/families/{family}); "
        "null marks a failed sensor",
        examples=[{"zone_air_temperature": 24.1, "it_power": 96.0}],
    )
    meters: Meters | None = Field(None, description="optional meters for the PUE/WUE metrics")
    on_invalid: Literal["reject", "fallback"] | None = Field(
        None,
        description="a missing, non-finite or out-of-range reading: 'reject' -> 422 naming the field and "
        "its range; 'fallback' -> conservative controller. Default: DCOPILOT_ACTIONS_ON_INVALID",
    )


class Override(BaseModel):
    action: str
    kind: Literal["clamp", "rate_limit"]
    requested: float
    applied: float


class Safety(BaseModel):
    acted: bool = Field(description="the safety layer changed the policy's output or replaced it")
    fallback: bool
    fallback_reasons: list[str] = Field(
        description="missing | non_finite | out_of_range | stale | sla_violation | no_policy"
    )
    overrides: list[Override]
    messages: list[str]


class StepSla(BaseModel):
    temperature_violation: float | None = Field(description="C outside the band")
    humidity_violation: float | None = Field(None, description="%RH outside the band")
    ok: bool | None


class ActionOut(BaseModel):
    zone_id: str
    timestamp: float
    mode: Literal["policy", "fallback"]
    setpoints: dict[str, float]
    policy_id: str | None
    spec_id: int | None
    revision: int | None
    safety: Safety
    sla: StepSla
    compute_us: float = Field(description="time inside the service for this step (µs)")
