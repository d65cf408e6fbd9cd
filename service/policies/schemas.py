from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class PolicyOut(BaseModel):
    policy_id: str
    family: str
    artefact_version: str
    artefact_hash: str
    artefact_loaded: bool = Field(description="the artefact that generated it is the one loaded now")
    weights_hash: str = Field(description="sha256 of the float32 theta vector (little-endian)")
    n_params: int
    mu: dict[str, float]
    psi: dict[str, float]
    generation_us: float = Field(description="hypernetwork forward time when it was first generated")
    created_at: datetime
    main_policy: dict[str, Any] | None = None
    observations: list[str] | None = None
    actions: list[str] | None = None
    weights_url: str


class Normalisation(BaseModel):
    """The artefact's normalisation: observation statistics (arrays) and how spec and action scale."""

    model_config = ConfigDict(extra="allow")
    obs_mean: list[float] = Field(description="per observation, manifest order")
    obs_std: list[float] = Field(description="per observation, manifest order")
    spec: str = Field("", description="how mu/psi are scaled for the hypernetwork (text)")
    action: str = Field("", description="how the main-policy mean maps to physical actions (text)")


class PolicyWeightsJson(BaseModel):
    format: str = Field(description="dcopilot-main-policy-v1")
    policy: PolicyOut
    layout: list[dict[str, Any]] = Field(description="[{name, offset, shape}] slices of theta")
    observations: list[dict[str, Any]]
    actions: list[dict[str, Any]]
    normalisation: Normalisation
    action_mapping: str
    theta: list[float]
