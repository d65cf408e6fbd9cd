from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field


class StepRecord(BaseModel):
    """One served control step as recorded (written in batches, ~0.2 s after the response)."""

    id: int = Field(description="record id, increasing; the page cursor")
    t: float = Field(description="control-step time, epoch seconds (UTC)")
    time: datetime = Field(description="the same time, ISO 8601 UTC")
    mode: Literal["policy", "fallback"] = Field(description="which controller acted")
    fallback_reasons: list[str]
    spec_id: int | None = Field(description="the active spec revision's id (GET /v1/specs/{spec_id})")
    policy_id: str | None
    temperature_violation: float | None = Field(description="C outside the band")
    humidity_violation: float | None = Field(description="%RH outside the band")
    observation: dict[str, float | None] = Field(description="the readings sent, physical units")
    setpoints: dict[str, float] = Field(description="the setpoints returned, physical units")
    compute_us: float


class StepHistory(BaseModel):
    zone_id: str
    steps: list[StepRecord] = Field(description="oldest first")
    next_after: int | None = Field(None, description="pass as ?after= for the next page; null: no more")
