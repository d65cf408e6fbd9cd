"""Key views: never the secret or its hash; env keys by their configured name only."""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.auth import GRANTS, Principal
from service.keys import repository as repo
from service.keys.schemas import KeyList, KeyOut, Me
from service.settings import Settings


def me(principal: Principal) -> Me:
    return Me(
        name=principal.name,
        role=principal.role,
        permissions=sorted(GRANTS.get(principal.role, frozenset())),
    )


def list_keys(session: Session, settings: Settings) -> KeyList:
    env = [
        KeyOut(
            id=None,
            name=f"env:{name}",
            role=role,
            source="environment",
            key_prefix=None,
            created_at=None,
            revoked_at=None,
            active=True,
        )
        for role, name, _ in settings.env_keys
    ]
    db = [
        KeyOut(
            id=k.id,
            name=k.name,
            role=k.role,
            source="database",
            key_prefix=k.key_prefix,
            created_at=k.created_at,
            revoked_at=k.revoked_at,
            active=k.revoked_at is None,
        )
        for k in repo.all_keys(session)
    ]
    return KeyList(keys=env + db)
