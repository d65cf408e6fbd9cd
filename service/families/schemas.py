from __future__ import annotations

from typing import Any

from pydantic import BaseModel


class VarOut(BaseModel):
    name: str
    unit: str
    low: float
    high: float


class ActionVarOut(VarOut):
    conservative: float


class FamilyOut(BaseModel):
    family: str
    title: str
    artefact_version: str
    artefact_hash: str
    created_at: str
    observations: list[VarOut]
    actions: list[ActionVarOut]
    mu: list[VarOut]
    psi: list[VarOut]
    sla: dict[str, float]
    main_policy: dict[str, Any]
    mu_estimator: dict[str, Any] | None = None
    evaluation: dict[str, Any]


class FamilyList(BaseModel):
    families: list[FamilyOut]
    errors: dict[str, str]
