from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Path, Query

from service.actions import history
from service.actions.history_schemas import StepHistory
from service.auth import Permission
from service.deps import PrincipalFor, SessionDep
from service.schemas import ERROR_RESPONSES, ZoneId

router = APIRouter(tags=["actions"], responses=ERROR_RESPONSES)


@router.get(
    "/v1/zones/{zone_id}/history",
    response_model=StepHistory,
    summary="The zone's step records, oldest first, paginated",
    description="Each served control step: time, which controller acted (policy or fallback, and why), the "
    "active spec, the SLA violation, the readings and the setpoints. Filter by step time with from/to (ISO "
    "8601 or epoch seconds); page with after=next_after. Records are written in batches (~0.2 s late).",
)
def get_history(
    zone_id: Annotated[ZoneId, Path()],
    session: SessionDep,
    _: PrincipalFor(Permission.READ),
    t_from: Annotated[
        datetime | None, Query(alias="from", description="steps at or after this time (ISO 8601 or epoch s)")
    ] = None,
    t_to: Annotated[datetime | None, Query(alias="to", description="steps at or before this time")] = None,
    after: Annotated[int | None, Query(ge=0, description="records after this id (next_after)")] = None,
    limit: Annotated[int, Query(ge=1, le=5000)] = 1000,
) -> dict:
    return history.history(session, zone_id, t_from, t_to, after, limit)
