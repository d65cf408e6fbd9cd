from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Response

from service.auth import Permission
from service.deps import PrincipalFor, SessionDep, ZonesDep
from service.schemas import ERROR_RESPONSES, ZoneId
from service.zones import service
from service.zones.schemas import ZoneList, ZoneOut, ZonePut

router = APIRouter(prefix="/v1/zones", tags=["zones"], responses=ERROR_RESPONSES)
ZonePath = Annotated[ZoneId, Path()]


@router.put(
    "/{zone_id}",
    response_model=ZoneOut,
    responses={201: {"model": ZoneOut, "description": "zone created"}},
    summary="Create or update a zone bound to a family (optionally with a spec)",
)
def put_zone(
    zone_id: ZonePath,
    body: ZonePut,
    response: Response,
    session: SessionDep,
    zones: ZonesDep,
    principal: PrincipalFor(Permission.SPECS),
) -> ZoneOut:
    view, created = zones.put(session, zone_id, body, principal.name)
    response.status_code = 201 if created else 200
    return view


@router.get("", response_model=ZoneList, summary="Every zone with its active spec")
def list_zones(session: SessionDep, _: PrincipalFor(Permission.READ)) -> ZoneList:
    return service.list_zones(session)


@router.get(
    "/{zone_id}", response_model=ZoneOut, summary="One zone: active spec and policy, SLA, mu estimate"
)
def get_zone(zone_id: ZonePath, session: SessionDep, _: PrincipalFor(Permission.READ)) -> ZoneOut:
    return service.get_zone(session, zone_id)
