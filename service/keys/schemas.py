from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field

from service.auth import Permission


class Me(BaseModel):
    name: str = Field(description="the actor recorded with what this key does")
    role: str
    permissions: list[Permission]


class KeyOut(BaseModel):
    id: int | None = Field(description="database id (revoke-key takes it or the prefix); null for env keys")
    name: str
    role: str
    source: Literal["database", "environment"]
    key_prefix: str | None = Field(description="first characters of a database key; env keys show none")
    created_at: datetime | None
    revoked_at: datetime | None
    active: bool


class KeyList(BaseModel):
    keys: list[KeyOut]
