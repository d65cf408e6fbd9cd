from __future__ import annotations

from typing import Annotated

import orjson
from fastapi import APIRouter, Path
from fastapi.responses import Response

from service.actions.schemas import ActionOut, ActionRequest
from service.auth import Permission
from service.deps import ActionsDep, PrincipalFor
from service.schemas import ERROR_RESPONSES, ZoneId

router = APIRouter(tags=["actions"], responses=ERROR_RESPONSES)


@router.post(
    "/v1/zones/{zone_id}/actions",
    response_model=ActionOut,
    summary="The control step: observation in, setpoints out",
    description="Runs the zone's active generated policy (deterministic mean, physical units), then the "
    "safety layer: clamps to actuator bounds and rate limits, or replaces the policy with the conservative "
    "fallback controller when a reading is missing, non-finite, out of range or stale, when the zone "
    "violates its SLA by more than the margin, or when the zone has no active spec. `safety` says what it "
    "did and why.",
)
async def post_action(
    zone_id: Annotated[ZoneId, Path()],
    body: ActionRequest,
    actions: ActionsDep,
    _: PrincipalFor(Permission.CONTROL),
) -> Response:
    return Response(orjson.dumps(await actions.serve(zone_id, body)), media_type="application/json")
