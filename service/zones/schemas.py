from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from service.schemas import FamilyId, Integration, StrictModel
from service.specs.schemas import SpecCreate, SpecOut
from service.telemetry.schemas import MuVectorOut


class ZonePut(StrictModel):
    family: FamilyId
    title: str = Field("", max_length=200)
    auto_mu: bool = Field(True, description="let telemetry re-estimate mu and regenerate the policy")
    time_zone: str = Field(
        "UTC",
        min_length=1,
        max_length=64,
        description="IANA time zone of the site (e.g. Europe/Berlin): the service derives the time-of-day "
        "observations from each step's timestamp in it",
        examples=["UTC"],
    )
    integration: Integration = Field(
        "direct",
        description="direct: the service writes every setpoint of the family, the airflow fraction included; "
        "supervisory: the site's own fan/VAV loop keeps the airflow, the service writes the supply-air "
        "setpoint and that loop's temperature setpoint (loop_setpoint), and the BMS sends the airflow the "
        "loop achieved as previous_airflow_fraction (docs/integration.md, 'Direct or supervisory')",
    )
    spec: SpecCreate | None = Field(None, description="optional spec, activated at once")


class SlaState(BaseModel):
    state: Literal["ok", "violating", "stale", "unknown"] = Field(
        description="ok | violating: the last step was inside | outside its SLA bands; stale: the last step "
        "reached the service more than stale_after_s ago (the BMS is silent: its last state is not known to "
        "hold; the violation fields are the last step's); unknown: no step yet"
    )
    temperature_violation: float | None = Field(None, description="C outside the band at the last step")
    humidity_violation: float | None = Field(None, description="%RH outside the band at the last step")
    mode: str | None = Field(None, description="policy | fallback at the last step")
    last_step_at: datetime | None = Field(None, description="the last step's timestamp (the BMS's clock)")
    last_step_received_at: datetime | None = Field(
        None, description="when the service received the last step (server clock)"
    )
    last_step_age_s: float | None = Field(
        None, description="seconds from last_step_received_at to this response (server clock)"
    )
    stale_after_s: float = Field(
        description="the age past which the state is stale (DCOPILOT_ZONE_STALE_AFTER_S)"
    )


class TrustEventOut(BaseModel):
    event: Literal["distrusted", "probation", "restored", "re_enabled", "cleared_by_spec"]
    actor: str = Field(description="'safety-layer' or the API key's name")
    reason: str
    fallback_share: float | None = Field(
        None, description="the share of the policy's steps the zone left its band on (distrusted, restored)"
    )
    at: datetime


class PolicyTrust(BaseModel):
    state: Literal["trusted", "distrusted", "probation"] = Field(
        description="distrusted: after a full window the zone left its SLA band on more than "
        "DCOPILOT_DISTRUST_SHARE of the steps the policy served; the fallback serves until probation_at, "
        "POST /v1/zones/{zone_id}/policy-trust or a new spec revision. probation: the policy serves again "
        "(the hand-off still guards it) and is distrusted again if it fails, else trusted after a full window"
    )
    since: datetime | None = Field(
        None, description="distrusted: when the safety layer distrusted the policy; probation: when it began"
    )
    fallback_share: float | None = Field(None, description="the share that tripped it")
    probation_at: datetime | None = Field(
        None,
        description="distrusted: when the policy is retried on probation (DCOPILOT_DISTRUST_PROBATION_AFTER_S, "
        "doubled per failed probation)",
    )
    probation_count: int = Field(0, description="failed probations since trust was last given")
    last_event: TrustEventOut | None = None


class PolicyTrustIn(StrictModel):
    reason: str = Field(
        min_length=3, max_length=2000, description="why the policy is trusted again (kept in the registry)"
    )


class PolicyTrustOut(PolicyTrust):
    zone_id: str
    events: list[TrustEventOut] = Field(description="the zone's trust registry, newest first")


class ZoneOut(BaseModel):
    id: str
    family: str
    title: str
    auto_mu: bool
    time_zone: str = Field(description="IANA time zone of the time-of-day observations")
    integration: Integration = Field(description="direct | supervisory: which setpoints the service writes")
    created_at: datetime
    created_by: str
    updated_at: datetime
    version: int = Field(description="bumped on every activation and policy-trust change")
    active_spec: SpecOut | None
    active_policy_id: str | None
    sla: SlaState
    mu_estimate: float | None = Field(None, description="latest telemetry estimate of server_units")
    mu_estimate_stderr: float | None = Field(
        None, description="standard error of the estimate (server units)"
    )
    mu_estimate_status: str | None = Field(
        None,
        description="ok | uncertain (a difference within its error) | outside_envelope (flagged: only the "
        "envelope edge is used) | ratio_model (too little utilisation spread: the artefact's power model)",
    )
    mu_estimate_at: datetime | None = Field(None, description="sample time of that estimate")
    mu_pending_since: datetime | None = Field(None, description="sample time a sustained mu change began")
    mu_vector: MuVectorOut | None = Field(
        None, description="the whole identified mu with a standard error and status per parameter"
    )
    policy_trust: PolicyTrust


class ZoneList(BaseModel):
    zones: list[ZoneOut]


class ZoneEventOut(BaseModel):
    kind: str
    actor: str
    reason: str
    at: datetime
    detail: dict[str, Any]


class ZoneArchived(BaseModel):
    """A zone was archived: it serves nothing more, its telemetry is purged, its registry stays."""

    zone_id: str
    archived_at: datetime
    archived_by: str
    reason: str
    purged: dict[str, int] = Field(description="rows deleted: telemetry_aggregates, step_records")
    revisions_kept: int = Field(description="spec revisions that stay in the registry (GET /v1/specs/{id})")
