"""Typed FastAPI dependencies: the DB session (commit or roll back), app state, principal and role checks."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated, Any

from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from service.actions.service import ActionService
from service.auth import (
    ANONYMOUS_VIEWER,
    DEV_ADMIN,
    Authenticator,
    Permission,
    Principal,
    forbidden_message,
    missing_key_message,
)
from service.db.unit_of_work import unit_of_work
from service.errors import ForbiddenError, UnauthorizedError, UnavailableError
from service.families.service import ArtefactRegistry
from service.metrics import ServiceMetrics
from service.middleware import presented_key
from service.policies.cache import PolicyCache
from service.policies.service import WeightsStore
from service.settings import Settings
from service.specs.service import SpecService
from service.telemetry.service import TelemetryService
from service.zones.service import ZoneService

_bearer = HTTPBearer(auto_error=False, description="API key as a bearer token")
_api_key = APIKeyHeader(name="X-API-Key", auto_error=False, description="API key")


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_session(request: Request) -> Iterator[Session]:
    """One session per request, the request's only commit point: committed when the handler returns,
    rolled back when it raises (:func:`service.db.unit_of_work.unit_of_work`). While the database monitor
    says the database is unreachable or hung: 503 ``unavailable`` at once, with no waiting."""
    state = request.app.state.db_monitor.state()
    if not state.ok:
        raise UnavailableError(f"the database is unavailable ({state.detail}); retry later")
    yield from unit_of_work(request.app.state.sessions)


async def get_registry(request: Request) -> ArtefactRegistry:
    return request.app.state.registry


async def get_cache(request: Request) -> PolicyCache:
    return request.app.state.cache


async def get_metrics(request: Request) -> ServiceMetrics:
    return request.app.state.metrics


async def get_actions(request: Request) -> ActionService:
    return request.app.state.actions


async def get_weights(request: Request) -> WeightsStore:
    return request.app.state.weights


async def get_specs(request: Request) -> SpecService:
    return request.app.state.specs


async def get_zones(request: Request) -> ZoneService:
    return request.app.state.zones


async def get_telemetry(request: Request) -> TelemetryService:
    return request.app.state.telemetry


SessionDep = Annotated[Session, Depends(get_session, scope="function")]
SettingsDep = Annotated[Settings, Depends(get_settings)]
RegistryDep = Annotated[ArtefactRegistry, Depends(get_registry)]
CacheDep = Annotated[PolicyCache, Depends(get_cache)]
MetricsDep = Annotated[ServiceMetrics, Depends(get_metrics)]
ActionsDep = Annotated[ActionService, Depends(get_actions)]
WeightsDep = Annotated[WeightsStore, Depends(get_weights)]
SpecsDep = Annotated[SpecService, Depends(get_specs)]
ZonesDep = Annotated[ZoneService, Depends(get_zones)]
TelemetryDep = Annotated[TelemetryService, Depends(get_telemetry)]


async def get_principal_optional(
    request: Request,
    bearer: Annotated[HTTPAuthorizationCredentials | None, Security(_bearer)],
    api_key: Annotated[str | None, Security(_api_key)],
) -> Principal | None:
    return await resolve_principal(request, api_key or (bearer.credentials if bearer is not None else None))


async def resolve_principal(request: Request, key: str | None) -> Principal | None:
    """The key's principal (None without a key); an unknown or revoked key is 401."""
    settings: Settings = request.app.state.settings
    if settings.auth_disabled:
        return DEV_ADMIN
    if not key:
        return None
    authenticator: Authenticator = request.app.state.authenticator
    principal = authenticator.cached(key)  # memory; a database lookup runs in a thread
    if principal is None:
        principal = await run_in_threadpool(authenticator.authenticate, key)
    if principal is None:
        raise UnauthorizedError("the API key is unknown or revoked")
    return principal


async def authorize(request: Request, permission: Permission) -> Principal:
    """What ``PrincipalFor(permission)`` checks, for a lean route that solves no dependencies."""
    principal = await resolve_principal(request, presented_key(request.scope))
    return await _REQUIRE[permission](request, principal)


def require(permission: Permission) -> Callable[..., Any]:
    async def dependency(
        request: Request, principal: Annotated[Principal | None, Depends(get_principal_optional)]
    ) -> Principal:
        if principal is None:
            if permission is Permission.READ and request.app.state.settings.open_reads:
                return ANONYMOUS_VIEWER
            raise UnauthorizedError(missing_key_message(request.headers.get("authorization")))
        if not principal.can(permission):
            raise ForbiddenError(forbidden_message(principal.role, permission))
        return principal

    dependency.__name__ = f"require_{permission.value}"
    return dependency


_REQUIRE = {p: require(p) for p in Permission}

# The caller, checked for one permission: a route declares e.g. ``principal: SpecsPrincipal``.
ReadPrincipal = Annotated[Principal, Depends(_REQUIRE[Permission.READ])]
ControlPrincipal = Annotated[Principal, Depends(_REQUIRE[Permission.CONTROL])]
SpecsPrincipal = Annotated[Principal, Depends(_REQUIRE[Permission.SPECS])]
WeightsPrincipal = Annotated[Principal, Depends(_REQUIRE[Permission.WEIGHTS])]
KeysPrincipal = Annotated[Principal, Depends(_REQUIRE[Permission.KEYS])]


def PrincipalFor(permission: Permission) -> Any:  # noqa: N802 - reads like a type in signatures
    """Deprecated spelling of the aliases above (not a static type: mypy refuses it in annotations)."""
    return Annotated[Principal, Depends(_REQUIRE[permission])]
