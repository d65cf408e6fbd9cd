from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, Field, field_validator

from service.schemas import FiniteFloat, StrictModel, Units, VarName

Reason = Annotated[
    str,
    Field(
        min_length=1,
        max_length=500,
        description="why (kept in the registry with who and when); required, not blank",
        examples=["raise the setpoint for the summer efficiency campaign (ticket OPS-1234)"],
    ),
]


def _not_blank(v: str) -> str:
    if not v.strip():
        raise ValueError("must say why (a non-blank text)")
    return v.strip()


class SpecDraft(StrictModel):
    """A spec as an operator drafts it: what the preview checks (no reason needed yet)."""

    family: str | None = Field(
        None, max_length=64, description="optional guard: refused unless it is the zone's family (exact id)"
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
    allow_extrapolation: bool = Field(
        False, description="accept a spec outside the trained envelope; the revision is then flagged"
    )


class SpecCreate(SpecDraft):
    """A spec to activate: a draft plus the operator's reason."""

    reason: Reason

    _reason_not_blank = field_validator("reason")(_not_blank)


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
    rollback_of: int | None = Field(
        None, description="the earlier revision this one re-activated (a rollback), else null"
    )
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


class SpecChange(BaseModel):
    section: Literal["mu", "psi"]
    name: str
    unit: str
    active: float | None = Field(description="value in the active revision (null: no active spec)")
    proposed: float


class PolicyOutputPreview(BaseModel):
    """The policies' setpoints at the zone's last recorded observation (clamped to the actuator bounds;
    before rate limits and the fallback, which depend on the step they are served at)."""

    t: float = Field(description="time of that recorded step, epoch seconds")
    time: datetime
    active: dict[str, float] | None = Field(description="the active revision's policy (null: no active spec)")
    proposed: dict[str, float] = Field(description="the policy this draft would generate")


class SpecPreview(BaseModel):
    """What posting the draft would do; nothing is written."""

    zone_id: str
    family: str
    active_revision: int | None = Field(description="the revision the draft is compared with")
    mu: dict[str, float] = Field(description="validated mu the revision would get")
    mu_source: Literal["request", "telemetry_estimate", "active_spec"]
    psi: dict[str, float] = Field(description="validated psi the revision would get")
    inside_envelope: bool
    envelope_violations: list[str]
    accepted: bool = Field(
        description="a post of this draft would be accepted (inside the envelope, or allow_extrapolation)"
    )
    refusal: str | None = Field(None, description="why a post would be refused (422 outside_envelope)")
    changes: list[SpecChange] = Field(description="values that differ from the active revision")
    policy_output: PolicyOutputPreview | None = Field(
        None,
        description="setpoints of the active and the proposed policy at the last recorded observation; "
        "null when the zone has no recorded step with every reading present and plausible",
    )


class RollbackDraft(StrictModel):
    """A rollback as the operator considers it: what the rollback preview checks (no reason needed yet)."""

    allow_extrapolation: bool = Field(
        False,
        description="re-activate a revision that is outside the current artefact's envelope (a revision "
        "that was accepted as extrapolated may be re-activated without it)",
    )


class RollbackCreate(RollbackDraft):
    reason: Reason

    _reason_not_blank = field_validator("reason")(_not_blank)


class MuEstimateComparison(BaseModel):
    """The revision's mu against the zone's current telemetry estimate of it."""

    name: str = Field(description="the estimated mu value (server_units)")
    estimate: float = Field(description="the zone's current telemetry estimate")
    stderr: float | None = Field(None, description="its standard error")
    status: str | None = Field(None, description="its status (ok, uncertain, outside_envelope, ...)")
    rollback: float = Field(description="the value the rollback would activate")
    difference: float = Field(description="rollback - estimate (negative: fewer than the estimate)")


class RollbackPreview(BaseModel):
    """What rolling back to ``revision`` would activate; nothing is written."""

    zone_id: str
    family: str
    revision: int = Field(description="the revision that would be re-activated")
    active_revision: int | None = Field(description="the revision it is compared with")
    mu: dict[str, float] = Field(description="mu the new revision would get (the old revision's)")
    psi: dict[str, float] = Field(description="psi the new revision would get (the old revision's)")
    already_active: bool = Field(
        description="the active revision already has this spec: a rollback would be refused (409)"
    )
    inside_envelope: bool
    envelope_violations: list[str]
    accepted: bool = Field(description="a rollback would be accepted (not already active; inside the "
                           "envelope, earlier accepted as extrapolated, or allow_extrapolation)")  # fmt: skip
    refusal: str | None = Field(None, description="why a rollback would be refused (409 or 422)")
    changes: list[SpecChange] = Field(description="values that differ from the active revision")
    mu_estimate: MuEstimateComparison | None = Field(
        None, description="the revision's mu against the current telemetry estimate (null: no estimate)"
    )
    policy_output: PolicyOutputPreview | None = Field(
        None, description="setpoints of the active and the re-activated policy at the last recorded step"
    )
