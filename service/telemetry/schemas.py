from __future__ import annotations

from pydantic import BaseModel, Field

from service.schemas import FiniteFloat, NonNegativeFloat, StrictModel, Units, VarName
from service.specs.schemas import SpecOut
from service.timestamps import Timestamp

MAX_SAMPLES = 10_000


class Sample(StrictModel):
    timestamp: Timestamp = Field(description="sample time")
    it_power: NonNegativeFloat = Field(description="IT electrical power of the zone, kW")
    workload_utilisation: FiniteFloat = Field(ge=0, le=1, description="server utilisation 0..1")
    extra: dict[VarName, FiniteFloat] | None = Field(
        None, description="other readings by observation name (physical units), range-checked"
    )


class TelemetryPost(StrictModel):
    samples: list[Sample] = Field(min_length=1, max_length=MAX_SAMPLES)
    units: Units = None


class TelemetryOut(BaseModel):
    zone_id: str
    accepted: int
    mu_estimate: float | None = Field(description="server_units estimated over the window")
    mu_estimate_stderr: float | None = Field(None, description="standard error of that estimate (units)")
    mu_estimate_status: str | None = Field(
        None,
        description="ok | uncertain | outside_envelope (flagged; only the envelope edge is used) | ratio_model",
    )
    mu_active: float | None = Field(description="server_units of the active spec")
    pending_since: float | None = Field(description="sample time a sustained change began (epoch s)")
    regenerated: bool = Field(description="a telemetry-driven revision was activated by this post")
    spec: SpecOut | None = None
    note: str = ""
