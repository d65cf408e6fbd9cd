"""Routes of the operator steps around a spec post: preview, rollback preview and rollback."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from service.deps import RegistryDep, SessionDep, SpecsDep, SpecsPrincipal
from service.schemas import ERROR_RESPONSES, MAX_DB_INT, ErrorResponse, ZoneId
from service.specs import revisions, rollback
from service.specs.schemas import (
    RollbackCreate,
    RollbackDraft,
    RollbackPreview,
    SpecDraft,
    SpecOut,
    SpecPreview,
)

router = APIRouter(tags=["specs"], responses=ERROR_RESPONSES)
ZonePath = Annotated[ZoneId, Path()]
RevisionPath = Annotated[
    int, Path(ge=1, le=MAX_DB_INT, description="per-zone revision number to re-activate")
]


@router.post(
    "/v1/zones/{zone_id}/specs/preview",
    response_model=SpecPreview,
    summary="Preview a spec: validate it and show what would change, writing nothing",
    description="Runs the same resolution and checks as a post (omitted mu from the telemetry estimate or "
    "the active spec, omitted psi from the active spec; names, units, finite numbers, trained envelope) and "
    "returns the validated mu/psi, the envelope verdict (accepted, or the refusal a post would get) and the "
    "values that differ from the active revision. No revision, policy or zone change is recorded. Needs the "
    "specs permission (operator, admin): a preview is the first half of a post.",
)
def preview_spec(
    zone_id: ZonePath,
    body: SpecDraft,
    session: SessionDep,
    registry: RegistryDep,
    _: SpecsPrincipal,
) -> SpecPreview:
    return revisions.preview(session, registry, zone_id, body)


@router.post(
    "/v1/zones/{zone_id}/specs/{revision}/rollback",
    status_code=201,
    response_model=SpecOut,
    responses={409: {"model": ErrorResponse, "description": "that revision's spec is already active"}},
    summary="Roll back: re-activate an earlier revision as a new revision",
    description="Copies the (mu, psi) of revision `revision` of the zone into a NEW revision with the "
    "caller as actor, the given reason and `rollback_of` set, generates its policy and activates it. The "
    "history is never rewritten. A revision outside the current artefact's envelope is refused (422 "
    "outside_envelope) unless it was accepted as extrapolated before or allow_extrapolation is true. A "
    "rollback whose spec is already the active one (a repeat, or a rollback to the active revision) is 409; "
    "concurrent rollbacks, from any process, make one revision (the zone's write lock in the database).",
)
def rollback_spec(
    zone_id: ZonePath,
    revision: RevisionPath,
    body: RollbackCreate,
    session: SessionDep,
    specs: SpecsDep,
    principal: SpecsPrincipal,
) -> SpecOut:
    return rollback.rollback(session, specs, zone_id, revision, body, principal.name)


@router.post(
    "/v1/zones/{zone_id}/specs/{revision}/rollback/preview",
    response_model=RollbackPreview,
    summary="Preview a rollback: what it would activate, writing nothing",
    description="The (mu, psi) a rollback to `revision` would re-activate, the values that differ from the "
    "active revision, the revision's mu against the zone's current telemetry estimate (a rollback restores "
    "the old mu, e.g. 120 servers while the estimate says 145), the envelope verdict and whether the "
    "rollback would be refused (already_active: 409). The body is optional. Needs the specs permission.",
)
def preview_rollback(
    zone_id: ZonePath,
    revision: RevisionPath,
    session: SessionDep,
    registry: RegistryDep,
    _: SpecsPrincipal,
    body: RollbackDraft | None = None,
) -> RollbackPreview:
    return rollback.preview(session, registry, zone_id, revision, body or RollbackDraft())
