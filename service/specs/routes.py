from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query

from service.deps import ReadPrincipal, SessionDep, SpecsDep, SpecsPrincipal
from service.schemas import ERROR_RESPONSES, MAX_DB_INT, ZoneId
from service.specs import service
from service.specs.schemas import SpecCreate, SpecList, SpecOut

router = APIRouter(tags=["specs"], responses=ERROR_RESPONSES)
ZonePath = Annotated[ZoneId, Path()]


@router.post(
    "/v1/zones/{zone_id}/specs",
    status_code=201,
    response_model=SpecOut,
    summary="Post a spec: generate its policy and activate it",
    description="Validates (mu, psi) against the family's trained envelope, generates the main-policy "
    "weights with the hypernetwork (generation_us reports the time), records the revision with who/when/why "
    "and makes it active for every process sharing the database (within ~0.5 s). Outside the envelope it is "
    "refused with 422 outside_envelope unless allow_extrapolation is true, which flags the revision.",
)
def post_spec(
    zone_id: ZonePath,
    body: SpecCreate,
    session: SessionDep,
    specs: SpecsDep,
    principal: SpecsPrincipal,
) -> SpecOut:
    return specs.post(session, zone_id, body, principal.name)


@router.get("/v1/zones/{zone_id}/specs", response_model=SpecList, summary="Revisions, newest first")
def list_specs(
    zone_id: ZonePath,
    session: SessionDep,
    _: ReadPrincipal,
    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
    before: Annotated[
        int | None, Query(ge=1, le=MAX_DB_INT, description="revisions older than this revision")
    ] = None,
) -> SpecList:
    return service.list_specs(session, zone_id, limit, before)


@router.get("/v1/specs/{spec_id}", response_model=SpecOut, summary="One spec revision by id")
def get_spec(
    spec_id: Annotated[int, Path(ge=1, le=MAX_DB_INT)], session: SessionDep, _: ReadPrincipal
) -> SpecOut:
    return service.get_spec(session, spec_id)
