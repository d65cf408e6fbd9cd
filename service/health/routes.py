from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from service.auth import Permission, Principal
from service.deps import get_principal_optional, require
from service.health.service import readiness
from service.schemas import ErrorResponse

_AUTH: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorResponse, "description": "an unknown key, or no key where the endpoint is not open"},
    403: {"model": ErrorResponse, "description": "the key's role may not read"},
}
router = APIRouter(tags=["health"], responses=_AUTH)


def _open_or(permission: Permission, setting: str) -> Any:
    checker = require(permission)

    async def dependency(
        request: Request, principal: Annotated[Principal | None, Depends(get_principal_optional)]
    ) -> None:
        if not getattr(request.app.state.settings, setting):
            await checker(request, principal)

    return Depends(dependency)


@router.get(
    "/healthz", summary="The process is alive", dependencies=[_open_or(Permission.READ, "open_health")]
)
async def healthz() -> dict:
    return {"status": "ok"}


@router.get(
    "/readyz",
    responses={503: {"description": "not ready: the body says why (database, refused artefacts)"}},
    summary="Artefacts loaded and database reachable (503 otherwise)",
    dependencies=[_open_or(Permission.READ, "open_health")],
)
async def readyz(request: Request) -> JSONResponse:
    body = readiness(request.app)
    return JSONResponse(body, status_code=200 if body["ready"] else 503)


@router.get(
    "/metrics",
    summary="Prometheus metrics (text exposition format)",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}}},
    dependencies=[_open_or(Permission.READ, "open_metrics")],
)
async def metrics(request: Request) -> Response:
    return Response(generate_latest(request.app.state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
