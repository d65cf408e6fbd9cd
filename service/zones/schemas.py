from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from service.schemas import StrictModel, ZoneId
from service.specs.schemas import SpecCreate, SpecRevisionOut


class ZoneCreate(StrictModel):
    id: ZoneId
    family: str = Field(min_length=1, max_length=32, examples=["a"])
    title: str = Field("", max_length=200)
    auto_mu: bool = Field(True, description="let telemetry re-estimate mu and regenerate the policy")
    spec: SpecCreate | None = Field(None, description="optional first spec, activated at once")


class ZoneOut(BaseModel):
    id: str
    family: str
    title: str
    auto_mu: bool
    created_at: datetime
    created_by: str
    version: int = Field(description="activation counter")
    active: SpecRevisionOut | None
    mu_estimate: float | None = Field(None, description="latest telemetry estimate of mu")
    mu_pending_since: datetime | None = Field(None, description="sample time a sustained mu change began")


class ZoneList(BaseModel):
    zones: list[ZoneOut]
