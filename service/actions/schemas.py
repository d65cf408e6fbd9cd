from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from service.actions.safety.clock import RECENT_STEPS
from service.actions.safety.vocabulary import Controller, FallbackReason, OverrideKind
from service.schemas import ErrorDetail, Integration, NonNegativeFloat, StrictModel, Units, VarName, ZoneId
from service.timestamps import Timestamp

# Observation values may be null (sensor fault) or non-finite; the safety layer decides what that means.
Reading = Annotated[float, Field(strict=True, allow_inf_nan=True)] | None


class Meters(StrictModel):
    hvac_power: NonNegativeFloat | None = Field(None, description="cooling electrical power, kW")
    water: NonNegativeFloat | None = Field(None, description="water consumed over the last step, L")


class ActionRequest(StrictModel):
    timestamp: Timestamp = Field(description="observation time")
    observation: dict[VarName, Reading] = Field(
        description="the family's observations by name, physical units (see /v1/families/{family}); null "
        "marks a failed sensor. time_of_day_sin/cos may be left out (derived from timestamp in the zone's "
        "time_zone; sent values win), workload_next (default: workload_utilisation) and the previous_<action> "
        "observations of artefacts that declare them (absent or null: the setpoints the service last served "
        f"the zone within {RECENT_STEPS} control steps, else supply-air setpoint = the supply-air reading, other actions "
        "mid-range; a sent value, e.g. the BMS's active setpoint, wins)",
        examples=[{"zone_air_temperature": 24.1, "it_power": 96.0}],
    )
    units: Units = None
    meters: Meters | None = Field(None, description="optional meters for the PUE/WUE metrics and KPIs")
    on_invalid: Literal["reject", "fallback"] | None = Field(
        None,
        description="a missing, non-finite or out-of-range reading: 'reject' -> 422 naming the field and "
        "its range; 'fallback' -> conservative controller. Default: DCOPILOT_ACTIONS_ON_INVALID",
    )


class Override(BaseModel):
    action: str
    kind: OverrideKind = Field(
        description="clamp: actuator bounds; rate_limit: max change per step; envelope: a move predicted "
        "to take the zone within DCOPILOT_ENVELOPE_MARGIN_C of its band edge"
    )
    requested: float
    applied: float


class Handoff(BaseModel):
    state: Controller = Field(description="the SLA hand-off latch")
    in_band_steps: int = Field(description="consecutive steps inside the band with the return margin")
    return_after_steps: int = Field(description="steps in band before the policy gets the zone back")


class Safety(BaseModel):
    acted: bool = Field(description="the safety layer changed the policy's output or replaced it")
    controller: Controller = Field(description="which controller set the setpoints")
    fallback: bool
    fallback_reasons: list[FallbackReason] = Field(
        description="why the fallback acts: missing | non_finite | out_of_range | stale (readings); "
        "sla_violation (outside the band beyond the hand-off margin); recovering (back in band, the dwell "
        "before the policy returns); policy_distrusted (see /v1/zones/{zone_id}/policy-trust); no_policy"
    )
    overrides: list[Override]
    messages: list[str]
    handoff: Handoff
    policy_distrusted: bool = Field(
        description="the zone stays on the fallback until its probation (policy_trust.probation_at), a "
        "re-enable or a new spec revision"
    )
    fallback_share: float = Field(
        description="the distrust share: of the steps the policy served in the rolling day, the share after "
        "which the zone was outside its band (the fallback's own steps are not counted)"
    )


class StepSla(BaseModel):
    temperature_violation: float | None = Field(description="C outside the band")
    humidity_violation: float | None = Field(None, description="%RH outside the band")
    ok: bool | None


class ActionOut(BaseModel):
    zone_id: str
    timestamp: float
    mode: Controller
    setpoints: dict[str, float] = Field(
        description="what the BMS writes, physical units. direct zones: every action of the family. "
        "supervisory zones: the family's actions without the airflow fraction (the site's loop keeps the "
        "fan) and loop_setpoint, the temperature (C) that loop should hold (absent without an active spec)"
    )
    integration: Integration = Field(
        "direct", description="the zone's wiring (PUT /v1/zones/{zone_id}): which setpoints are written"
    )
    policy_id: str | None
    spec_id: int | None
    revision: int | None
    safety: Safety
    sla: StepSla
    compute_us: float = Field(description="time inside the service for this step (µs)")
    valid_until: float = Field(
        description="epoch seconds (timestamp + DCOPILOT_SETPOINT_VALIDITY_S): hold these setpoints until "
        "then if the service cannot be reached; after it, run the local fallback law"
    )
    derived: dict[str, float] = Field(
        default_factory=dict,
        description="observations the service filled in (time of day from timestamp and the zone's time "
        "zone; workload_next from workload_utilisation; previous_<action> from the setpoints last served or "
        "the initial rule)",
    )
    replayed: bool = Field(
        False,
        description="true: this zone was already served a step with this timestamp (a retry); this is that "
        "step's first answer, unchanged, and nothing was recorded or advanced again. Absent on a new step",
    )


MAX_BATCH = 1000


class BatchStep(ActionRequest):
    zone_id: ZoneId = Field(description="the zone this step is for")


class BatchRequest(StrictModel):
    steps: list[BatchStep] = Field(
        min_length=1, max_length=MAX_BATCH, description=f"one control step per zone (at most {MAX_BATCH})"
    )


class BatchItemError(BaseModel):
    zone_id: str | None
    status: int = Field(description="the HTTP status this step alone would have had")
    error: ErrorDetail


class BatchOut(BaseModel):
    results: list[ActionOut | BatchItemError] = Field(
        description="in request order: the step's ActionOut, or its error (the other steps are served)"
    )
    served: int
    failed: int
