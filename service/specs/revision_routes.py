"""Routes of the operator steps around a spec post: preview and rollback."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from service.deps import RegistryDep, SessionDep, SpecsDep, SpecsPrincipal
from service.schemas import ERROR_RESPONSES, MAX_DB_INT, ErrorResponse, ZoneId
from service.specs import revisions
from service.specs.schemas import RollbackCreate, SpecDraft, SpecOut, SpecPreview

router = APIRouter(tags=["specs"], responses=ERROR_RESPONSES)
ZonePath = Annotated[ZoneId, Path()]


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
    responses={409: {"model": ErrorResponse, "description": "that revision is already active"}},
    summary="Roll back: re-activate an earlier revision as a new revision",
    description="Copies the (mu, psi) of revision `revision` of the zone into a NEW revision with the "
    "caller as actor, the given reason and `rollback_of` set, generates its policy and activates it. The "
    "history is never rewritten. A revision outside the current artefact's envelope is refused (422 "
    "outside_envelope) unless it was accepted as extrapolated before or allow_extrapolation is true.",
)
def rollback_spec(
    zone_id: ZonePath,
    revision: Annotated[
        int, Path(ge=1, le=MAX_DB_INT, description="per-zone revision number to re-activate")
    ],
    body: RollbackCreate,
    session: SessionDep,
    specs: SpecsDep,
    principal: SpecsPrincipal,
) -> SpecOut:
    return revisions.rollback(session, specs, zone_id, revision, body, principal.name)
