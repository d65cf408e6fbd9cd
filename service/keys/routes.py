from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends

from service.auth import Permission, Principal
from service.deps import KeysPrincipal, SessionDep, SettingsDep, require
from service.keys import service
from service.keys.schemas import KeyList, Me
from service.schemas import ERROR_RESPONSES

router = APIRouter(tags=["keys"], responses=ERROR_RESPONSES)


@router.get(
    "/v1/me",
    response_model=Me,
    summary="The caller's name, role and permissions",
    description="What the presented key is recorded as and may do (the console signs in with it).",
)
def get_me(principal: Annotated[Principal, Depends(require(Permission.READ))]) -> Me:
    return service.me(principal)


@router.get(
    "/v1/keys",
    response_model=KeyList,
    summary="Every API key: name, role, prefix, created, revoked (admin)",
    description="Keys from DCOPILOT_API_KEYS (by name) and keys made with `python -m service create-key` "
    "(by prefix). Secrets and hashes are never returned.",
)
def list_keys(session: SessionDep, settings: SettingsDep, _: KeysPrincipal) -> KeyList:
    return service.list_keys(session, settings)
