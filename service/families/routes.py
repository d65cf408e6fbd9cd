from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from service.deps import ReadPrincipal, RegistryDep
from service.families.schemas import FamilyList, FamilyOut, PointList
from service.families.service import family_list, family_view, points, points_csv
from service.schemas import ERROR_RESPONSES

router = APIRouter(prefix="/v1/families", tags=["families"], responses=ERROR_RESPONSES)


@router.get("", response_model=FamilyList, summary="Loaded artefacts: schema and trained envelope")
def list_families(registry: RegistryDep, _: ReadPrincipal) -> FamilyList:
    return family_list(registry)


@router.get("/{family}", response_model=FamilyOut, summary="One family's observation/action schema")
def get_family(family: str, registry: RegistryDep, _: ReadPrincipal) -> FamilyOut:
    return family_view(registry.get(family))


@router.get(
    "/{family}/points",
    response_model=PointList,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}},
    summary="The family's BMS point list (JSON or CSV)",
    description="Every point a BMS maps for this family: observations to read and send, setpoints to write, "
    "optional meters; with unit, min, max, whether the action request needs it, a description and a "
    "suggested BACnet object type and engineering units.",
)
def get_points(
    family: str,
    registry: RegistryDep,
    _: ReadPrincipal,
    format: Annotated[Literal["json", "csv"], Query()] = "json",
) -> Any:
    art = registry.get(family)
    rows = points(art)
    if format == "csv":
        headers = {"Content-Disposition": f'attachment; filename="dcopilot-{family}-points.csv"'}
        return Response(points_csv(rows), media_type="text/csv; charset=utf-8", headers=headers)
    return {"family": art.family, "artefact_version": art.artefact_version, "points": rows}
