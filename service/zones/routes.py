from __future__ import annotations

from fastapi import APIRouter

from service.auth import Permission
from service.deps import CacheDep, MetricsDep, PrincipalFor, RegistryDep, SessionDep
from service.schemas import ERROR_RESPONSES, ZoneId
from service.zones import service
from service.zones.schemas import ZoneCreate, ZoneList, ZoneOut

router = APIRouter(prefix="/v1/zones", tags=["zones"], responses=ERROR_RESPONSES)


@router.post("", status_code=201, response_model=ZoneOut, summary="Create a zone bound to a family")
def create_zone(
    body: ZoneCreate,
    session: SessionDep,
    registry: RegistryDep,
    cache: CacheDep,
    metrics: MetricsDep,
    principal: PrincipalFor(Permission.SPECS),
) -> dict:
    return service.create_zone(session, registry, cache, metrics, body, principal.name)


@router.get("", response_model=ZoneList, summary="Every zone with its active spec")
def list_zones(session: SessionDep, _: PrincipalFor(Permission.READ)) -> dict:
    return service.list_zones(session)


@router.get("/{zone_id}", response_model=ZoneOut, summary="One zone: active spec, policy and why")
def get_zone(zone_id: ZoneId, session: SessionDep, _: PrincipalFor(Permission.READ)) -> dict:
    return service.get_zone(session, zone_id)
