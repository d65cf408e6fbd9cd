"""Typed FastAPI dependencies: DB session (commit or roll back), principal and role checks, app state."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from service.auth import ANONYMOUS_VIEWER, DEV_ADMIN, Permission, Principal
from service.errors import Forbidden, Unauthorized
from service.settings import Settings

if TYPE_CHECKING:
    from service.actions.service import ActionService
    from service.families.service import ArtefactRegistry
    from service.metrics import ServiceMetrics
    from service.policies.service import PolicyCache

_bearer = HTTPBearer(auto_error=False, description="API key as a bearer token")
_api_key = APIKeyHeader(name="X-API-Key", auto_error=False, description="API key")


def _state(request: Request, name: str) -> Any:
    return getattr(request.app.state, name)


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_session(request: Request) -> Iterator[Session]:
    """One session per request: committed when the handler returns, rolled back when it raises."""
    session: Session = request.app.state.sessions()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


SessionDep = Annotated[Session, Depends(get_session, scope="function")]
SettingsDep = Annotated[Settings, Depends(get_settings)]
RegistryDep = Annotated["ArtefactRegistry", Depends(lambda request: request.app.state.registry)]
CacheDep = Annotated["PolicyCache", Depends(lambda request: request.app.state.cache)]
MetricsDep = Annotated["ServiceMetrics", Depends(lambda request: request.app.state.metrics)]
ActionsDep = Annotated["ActionService", Depends(lambda request: request.app.state.actions)]


async def get_principal_optional(
    request: Request,
    bearer: Annotated[HTTPAuthorizationCredentials | None, Security(_bearer)],
    api_key: Annotated[str | None, Security(_api_key)],
) -> Principal | None:
    settings: Settings = request.app.state.settings
    if settings.auth_disabled:
        return DEV_ADMIN
    key = api_key or (bearer.credentials if bearer is not None else None)
    if not key:
        return None
    principal = request.app.state.authenticator.authenticate(key)
    if principal is None:
        raise Unauthorized("the API key is unknown or revoked")
    return principal


def require(permission: Permission) -> Callable[..., Any]:
    async def dependency(
        request: Request, principal: Annotated[Principal | None, Depends(get_principal_optional)]
    ) -> Principal:
        if principal is None:
            if permission is Permission.READ and request.app.state.settings.open_reads:
                return ANONYMOUS_VIEWER
            raise Unauthorized("missing API key: send 'Authorization: Bearer <key>' or 'X-API-Key: <key>'")
        if not principal.can(permission):
            raise Forbidden(
                f"role {principal.role!r} may not {permission.value}; see the README's role table"
            )
        return principal

    dependency.__name__ = f"require_{permission.value}"
    return dependency


_REQUIRE = {p: require(p) for p in Permission}


def PrincipalFor(permission: Permission) -> Any:  # noqa: N802 - reads like a type in signatures
    return Annotated[Principal, Depends(_REQUIRE[permission])]
