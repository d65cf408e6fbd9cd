from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Query
from fastapi.responses import Response

from service.actions import history, kpi
from service.actions.history_schemas import StepHistory, ZoneKpi
from service.deps import ReadPrincipal, RegistryDep, SessionDep, SettingsDep
from service.schemas import ERROR_RESPONSES, MAX_DB_INT, ZoneId
from service.timestamps import QueryTimestamp
from service.zones.service import live_zone

router = APIRouter(tags=["actions"], responses=ERROR_RESPONSES)


# the window of the history and KPI reads: the same query parameters, so the KPIs equal the history's sums
WindowFrom = Annotated[
    QueryTimestamp | None,
    Query(alias="from", description="steps at or after this time (ISO 8601 or epoch s)"),
]
WindowTo = Annotated[
    QueryTimestamp | None,
    Query(alias="to", description="steps before this time (half-open: a step at `to` is the next window's)"),
]


@router.get(
    "/v1/zones/{zone_id}/history",
    response_model=StepHistory,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}},
    summary="The zone's step records, oldest first, paginated",
    description="Each served control step: time, which controller acted (policy or fallback, and why), the "
    "active spec, the SLA violation, the readings and the setpoints. Filter by step time with from/to (ISO "
    "8601 or epoch seconds); page with after=next_after. Records are written in batches (~0.2 s late). "
    "format=csv gives the same page as CSV (readings obs_<name>, setpoints sp_<name>, meters meter_<name>; the "
    "next page's cursor in the X-Next-After header).",
)
def get_history(
    zone_id: Annotated[ZoneId, Path()],
    session: SessionDep,
    registry: RegistryDep,
    _: ReadPrincipal,
    t_from: WindowFrom = None,
    t_to: WindowTo = None,
    after: Annotated[
        int | None, Query(ge=0, le=MAX_DB_INT, description="records after this id (next_after)")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=5000)] = 1000,
    format: Annotated[Literal["json", "csv"], Query(description="csv: one row per step")] = "json",
) -> Any:
    page = history.history(session, zone_id, t_from, t_to, after, limit)
    if format == "json":
        return page
    art = registry.for_zone(live_zone(session, zone_id).family)
    headers = {"Content-Disposition": f'attachment; filename="{zone_id}-history.csv"'}
    if page["next_after"] is not None:
        headers["X-Next-After"] = str(page["next_after"])
    body = history.history_csv(page, art.obs_names, art.action_names)
    return Response(body, media_type="text/csv; charset=utf-8", headers=headers)


@router.get(
    "/v1/zones/{zone_id}/kpi",
    response_model=ZoneKpi,
    response_model_by_alias=True,
    summary="The zone's KPIs over a window, from its step records",
    description="Violation C·h and %RH·h, share of steps out of band, HVAC energy, water, PUE, WUE and the "
    "fallback share over the steps with from <= time < to (ISO 8601 or epoch seconds; omitted: open; "
    "half-open, so tiled windows such as days midnight to midnight add up to the whole). "
    "Each record counts one nominal control step; the numbers are the sums over the records that "
    "GET /v1/zones/{zone_id}/history returns for the same window.",
)
def get_kpi(
    zone_id: Annotated[ZoneId, Path()],
    session: SessionDep,
    settings: SettingsDep,
    _: ReadPrincipal,
    t_from: WindowFrom = None,
    t_to: WindowTo = None,
) -> dict:
    return kpi.kpi(session, zone_id, t_from, t_to, settings.control_step_s)
