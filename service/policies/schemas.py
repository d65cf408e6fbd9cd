from __future__ import annotations

from typing import Any

from pydantic import BaseModel


class PolicyOut(BaseModel):
    zone_id: str
    family: str
    policy_id: str
    revision: int
    mu: dict[str, float]
    psi: dict[str, float]
    extrapolated: bool
    artefact_version: str
    artefact_hash: str
    artefact_current: bool | None
    main_policy: dict[str, Any]
    observations: list[str]
    actions: list[str]
    normalisation: dict[str, list[float]]
    weights_url: str


class PolicyWeightsJson(BaseModel):
    policy: PolicyOut
    layout: list[dict[str, Any]]
    theta: list[float]
