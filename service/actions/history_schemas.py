from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field


class StepRecord(BaseModel):
    """One served control step as recorded (written in batches, ~0.2 s after the response)."""

    id: int = Field(description="record id, increasing; the page cursor")
    t: float = Field(description="control-step time, epoch seconds (UTC)")
    time: datetime | None = Field(
        description="the same time, ISO 8601 UTC (null if the stored time is unusable)"
    )
    mode: Literal["policy", "fallback"] = Field(description="which controller acted")
    fallback_reasons: list[str]
    spec_id: int | None = Field(description="the active spec revision's id (GET /v1/specs/{spec_id})")
    policy_id: str | None
    temperature_violation: float | None = Field(description="C outside the band")
    humidity_violation: float | None = Field(description="%RH outside the band")
    observation: dict[str, float | None] = Field(description="the readings sent, physical units")
    setpoints: dict[str, float] = Field(description="the setpoints returned, physical units")
    compute_us: float
    meters: dict[str, float] | None = Field(
        None, description="the request's meters: hvac_power (kW), water (L over the step)"
    )
    valid_until: float | None = Field(None, description="the setpoints' expiry, epoch seconds")


class StepHistory(BaseModel):
    zone_id: str
    steps: list[StepRecord] = Field(description="oldest first")
    next_after: int | None = Field(None, description="pass as ?after= for the next page; null: no more")


class ZoneKpi(BaseModel):
    """KPIs of a zone over a window, from its step records (each counts one nominal control step)."""

    zone_id: str
    from_: datetime | None = Field(None, alias="from", description="window start as asked (null: open)")
    to: datetime | None = Field(None, description="window end as asked (null: open)")
    first_step: datetime | None = Field(description="the first step record in the window")
    last_step: datetime | None = Field(description="the last step record in the window")
    steps: int = Field(description="step records in the window")
    step_s: float = Field(description="the nominal control step each record counts for (s)")
    temperature_violation_ch: float = Field(description="sum of temperature violation x step length, C·h")
    humidity_violation_rh_h: float = Field(description="sum of humidity violation x step length, %RH·h")
    out_of_band_share: float | None = Field(
        description="share of steps outside a band, of the steps whose violation is known"
    )
    fallback_share: float | None = Field(description="share of steps served by the fallback controller")
    it_energy_kwh: float = Field(description="sum of observation.it_power x step length, kWh")
    hvac_energy_kwh: float | None = Field(description="sum of meters.hvac_power x step length, kWh")
    water_l: float | None = Field(description="sum of meters.water, L")
    pue: float | None = Field(description="(IT + HVAC energy) / IT energy over the steps with an HVAC meter")
    wue_l_per_kwh: float | None = Field(description="water / IT energy over the steps with a water meter")
    hvac_metered_steps: int
    water_metered_steps: int

    model_config = {"populate_by_name": True}
