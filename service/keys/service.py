"""Key views: never the secret or its hash; env keys by their configured name only."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from service.auth import GRANTS, Principal
from service.keys import repository as repo
from service.settings import Settings


def me(principal: Principal) -> dict[str, Any]:
    return {
        "name": principal.name,
        "role": principal.role,
        "permissions": sorted(GRANTS.get(principal.role, frozenset())),
    }


def list_keys(session: Session, settings: Settings) -> dict[str, Any]:
    env = [
        {
            "id": None,
            "name": f"env:{name}",
            "role": role,
            "source": "environment",
            "key_prefix": None,
            "created_at": None,
            "revoked_at": None,
            "active": True,
        }
        for role, name, _ in settings.env_keys
    ]
    db = [
        {
            "id": k.id,
            "name": k.name,
            "role": k.role,
            "source": "database",
            "key_prefix": k.key_prefix,
            "created_at": k.created_at,
            "revoked_at": k.revoked_at,
            "active": k.revoked_at is None,
        }
        for k in repo.all_keys(session)
    ]
    return {"keys": env + db}
