from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from service.deps import CacheDep, ReadPrincipal, SessionDep, SettingsDep, SpecsPrincipal, ZonesDep
from service.errors import InvalidInputError
from service.schemas import ERROR_RESPONSES, ErrorResponse, ZoneId
from service.zones import service, trust
from service.zones.schemas import PolicyTrustIn, PolicyTrustOut, ZoneArchived, ZoneList, ZoneOut, ZonePut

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
    principal: SpecsPrincipal,
) -> ZoneOut:
    view, created = zones.put(session, zone_id, body, principal.name)
    response.status_code = 201 if created else 200
    return view


@router.delete(
    "/{zone_id}",
    response_model=ZoneArchived,
    summary="Archive a zone and purge its telemetry (recorded)",
    description="The zone stops serving (actions, telemetry, reads: 404 that says it was archived), its "
    "telemetry aggregates and step records are deleted, and a zone event records who, when, why and how "
    "many rows were purged. Its spec revisions stay in the registry (GET /v1/specs/{spec_id}, "
    "GET /v1/zones/{zone_id}/specs); the id is not reused.",
)
def archive_zone(
    zone_id: ZonePath,
    session: SessionDep,
    zones: ZonesDep,
    principal: SpecsPrincipal,
    reason: Annotated[str, Query(min_length=1, max_length=500, description="why (kept with who and when)")],
) -> ZoneArchived:
    if not reason.strip():
        raise InvalidInputError("reason: must say why (a non-blank text)", "reason")
    return zones.archive(session, zone_id, reason.strip(), principal.name)


@router.get("", response_model=ZoneList, summary="Every zone with its active spec")
def list_zones(session: SessionDep, settings: SettingsDep, _: ReadPrincipal) -> ZoneList:
    return service.list_zones(session, settings.zone_stale_after_s)


@router.get(
    "/{zone_id}", response_model=ZoneOut, summary="One zone: active spec and policy, SLA, mu estimate"
)
def get_zone(zone_id: ZonePath, session: SessionDep, settings: SettingsDep, _: ReadPrincipal) -> ZoneOut:
    return service.get_zone(session, zone_id, settings.zone_stale_after_s)


@router.get(
    "/{zone_id}/policy-trust",
    response_model=PolicyTrustOut,
    summary="The zone's policy trust state and its registry (who distrusted or re-enabled it, and why)",
)
def get_policy_trust(zone_id: ZonePath, session: SessionDep, _: ReadPrincipal) -> PolicyTrustOut:
    return trust.policy_trust(session, zone_id)


@router.post(
    "/{zone_id}/policy-trust",
    response_model=PolicyTrustOut,
    responses={409: {"model": ErrorResponse, "description": "the zone's policy is not distrusted"}},
    summary="Re-enable a distrusted policy (operator; the reason is recorded)",
    description="The safety layer distrusts a zone's policy when the fallback served more than "
    "DCOPILOT_DISTRUST_SHARE of a rolling day; the zone then stays on the fallback. This clears the flag "
    "in every process (within DCOPILOT_POLICY_CACHE_TTL_S) and restarts the rolling share; the event is "
    "recorded with the key's name and the reason. A new spec revision clears it too.",
)
def post_policy_trust(
    zone_id: ZonePath,
    body: PolicyTrustIn,
    session: SessionDep,
    cache: CacheDep,
    principal: SpecsPrincipal,
) -> PolicyTrustOut:
    return trust.re_enable(session, cache, zone_id, body.reason, principal.name)
