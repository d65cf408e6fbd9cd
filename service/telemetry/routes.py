from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from service.deps import ControlPrincipal, SessionDep, TelemetryDep
from service.schemas import ERROR_RESPONSES, ZoneId
from service.telemetry.schemas import TelemetryOut, TelemetryPost

router = APIRouter(tags=["telemetry"], responses=ERROR_RESPONSES)


@router.post(
    "/v1/zones/{zone_id}/telemetry",
    response_model=TelemetryOut,
    summary="Post IT power and other samples; re-estimates mu and may regenerate the policy",
    description="Samples are aggregated per bucket (DCOPILOT_TELEMETRY_BUCKET_S). The server-unit estimate "
    "is sum(P_IT) / sum(P_idle + (P_peak - P_idle) u) over the last DCOPILOT_MU_WINDOW_MINUTES of sample "
    "time, with the power model from the artefact's mu_estimator. When it differs from the active spec's mu "
    "by more than DCOPILOT_MU_CHANGE_THRESHOLD for DCOPILOT_MU_SUSTAIN_MINUTES, a new policy is generated and "
    "activated as a source=telemetry revision.",
)
def post_telemetry(
    zone_id: Annotated[ZoneId, Path()],
    body: TelemetryPost,
    session: SessionDep,
    telemetry: TelemetryDep,
    principal: ControlPrincipal,
) -> TelemetryOut:
    return telemetry.ingest(session, zone_id, body, principal.name)
