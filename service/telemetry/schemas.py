from __future__ import annotations

from typing import Any, Literal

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


class MuParameterOut(BaseModel):
    name: str = Field(description="a policy_artefact.plant_mu parameter")
    unit: str
    estimate: float | None = Field(description="None when not identifiable")
    stderr: float | None = Field(description="standard error (serial correlation included), same unit")
    status: Literal["ok", "uncertain", "not_identifiable", "outside_envelope"] = Field(
        description="ok | uncertain (error beyond the parameter's tolerance) | not_identifiable (no number: "
        "see reason) | outside_envelope (flagged; the policy reads the trained range's edge)"
    )
    envelope: list[float] = Field(
        description="[low, high] the status is judged against: the trained server units x peak kW for "
        "it_design_load, the physical range otherwise"
    )
    reason: str = ""


class MuVectorOut(BaseModel):
    """The whole identified mu from telemetry and the served airflow (docs/service.md, "mu estimator").
    Reported only: regeneration follows the server-unit estimate."""

    at: float = Field(description="sample time of the estimate (epoch s)")
    window_s: float = Field(description="sample time the fitted buckets span")
    n_buckets: int
    n_intervals: int = Field(description="heat-balance intervals in the room fit")
    inlet: str = Field(description="what stands in for the server inlet temperature")
    parameters: list[MuParameterOut]
    nuisance: dict[str, float] = Field(
        default_factory=dict,
        description="not in mu: m_design_kg_s and envelope_kw_per_k (fitted), crac_fan_kw (assumed: a specific fan heat x m_design), crac_fan_metered_share (intervals whose fan heat came from crac_fan_power readings instead)",
    )

    @classmethod
    def of(cls, stored: dict[str, Any]) -> MuVectorOut:
        return cls(**{**{k: v for k, v in stored.items() if k != "t"}, "at": stored["t"]})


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
    mu_vector: MuVectorOut | None = Field(
        None, description="the whole identified mu (the airflow per kW feeds plant-context inputs)"
    )
    note: str = ""
