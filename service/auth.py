"""API keys (stored as sha256 hashes) and roles.

Roles and what they may do:

| permission | viewer | integrator | operator | admin |
| --- | --- | --- | --- | --- |
| read (families, zones, specs, history) | yes | yes | yes | yes |
| control (telemetry, actions, weights download) | | yes | | yes |
| specs (create zones, post specs, weights download) | | | yes | yes |
| keys (list API keys) | | | | yes |
"""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from service.db.models import ApiKey, utcnow
from service.errors import UnavailableError
from service.settings import ROLES


class Permission(StrEnum):
    READ = "read"
    CONTROL = "control"
    SPECS = "specs"
    WEIGHTS = "weights"
    KEYS = "keys"


# what each permission lets a key do, as the 403 message says it
PERMISSION_TEXT = {
    Permission.READ: "read zones, specs and families",
    Permission.CONTROL: "post telemetry or ask for actions",
    Permission.SPECS: "create, change or archive zones and post specs",
    Permission.WEIGHTS: "download policy weights",
    Permission.KEYS: "list or manage API keys",
}
HOW_TO_SEND = (
    "send 'Authorization: Bearer <key>' (the word Bearer, a space, then the key) or 'X-API-Key: <key>'"
)


def missing_key_message(authorization: str | None) -> str:
    """The 401 message of a request that presented no usable key, given its Authorization header."""
    header = (authorization or "").strip()
    if not header:
        return f"Missing API key: {HOW_TO_SEND}."
    scheme = header.split(" ", 1)[0]
    if scheme.lower() == "bearer":
        return f"The Authorization header says Bearer but carries no key: {HOW_TO_SEND}."
    return f"The Authorization header has no 'Bearer' scheme (it looks like a bare key): {HOW_TO_SEND}."


def forbidden_message(role: str, permission: Permission) -> str:
    """The 403 message: which role the key has, what it tried, and which roles may."""
    allowed = sorted(r for r, g in GRANTS.items() if permission in g)
    roles = (
        f"the role {allowed[0]}"
        if len(allowed) == 1
        else f"the roles {', '.join(allowed[:-1])} and {allowed[-1]}"
    )
    return f"This API key has the role {role!r}, which may not {PERMISSION_TEXT[permission]}; a key with {roles} may."


GRANTS: dict[str, frozenset[Permission]] = {
    "viewer": frozenset({Permission.READ}),
    "integrator": frozenset({Permission.READ, Permission.CONTROL, Permission.WEIGHTS}),
    "operator": frozenset({Permission.READ, Permission.SPECS, Permission.WEIGHTS}),
    "admin": frozenset(Permission),
}


@dataclass(frozen=True)
class Principal:
    name: str
    role: str

    def can(self, permission: Permission) -> bool:
        return permission in GRANTS.get(self.role, frozenset())


ANONYMOUS_VIEWER = Principal("anonymous", "viewer")
DEV_ADMIN = Principal("dev-admin", "admin")


def hash_key(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def new_key() -> str:
    return "dcp_" + secrets.token_urlsafe(32)


def create_key(session: Session, role: str, name: str) -> tuple[ApiKey, str]:
    """Store a new key (hashed) and return the row and the plain key (shown once)."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}")
    key = new_key()
    row = ApiKey(name=name, role=role, key_hash=hash_key(key), key_prefix=key[:12])
    session.add(row)
    session.flush()
    return row, key


def revoke_key(session: Session, prefix_or_id: str) -> int:
    rows = session.scalars(
        select(ApiKey).where(
            (ApiKey.key_prefix == prefix_or_id)
            | (ApiKey.id == (int(prefix_or_id) if prefix_or_id.isdigit() else -1))
        )
    ).all()
    for r in rows:
        r.revoked_at = utcnow()
    return len(rows)


class Authenticator:
    """Resolves a presented key to a :class:`Principal`; DB lookups are cached for ``ttl`` seconds."""

    def __init__(
        self, sessions: sessionmaker[Session], env_keys: list[tuple[str, str, str]], ttl: float
    ) -> None:
        self._sessions, self._ttl = sessions, ttl
        # the actor is the configured name: no part of the secret is ever written to the registry
        self._env = {hash_key(k): Principal(f"env:{name}", role) for role, name, k in env_keys}
        # the configured keys by their plain text too (they are configuration, held in memory anyway):
        # the control path asks for the same key every step, and a dict lookup beats a SHA-256
        self._env_plain = {k: self._env[hash_key(k)] for _, _, k in env_keys}
        self._cache: dict[str, tuple[float, Principal | None]] = {}
        self._lock = threading.Lock()
        self.db_ok: Callable[[], bool] = lambda: True  # set to the database monitor's view by the app

    def cached(self, key: str) -> Principal | None:
        """The principal of an environment key or of a fresh cache entry; None when a lookup is needed
        (answers from memory only, so it may run on the event loop)."""
        p = self._env_plain.get(key)
        if p is not None:
            return p
        h = hash_key(key)
        p = self._env.get(h)
        if p is not None:
            return p
        hit = self._cache.get(h)
        if hit is not None and time.monotonic() - hit[0] < self._ttl:
            return hit[1]
        return None

    def authenticate(self, key: str) -> Principal | None:
        h = hash_key(key)
        p = self._env.get(h)
        if p is not None:
            return p
        now = time.monotonic()
        hit = self._cache.get(h)
        if hit is not None and now - hit[0] < self._ttl:
            return hit[1]
        if not self.db_ok():
            if hit is not None:
                return hit[1]  # the database is unreachable: the last answer keeps serving
            raise UnavailableError("the database is unavailable: this API key cannot be checked now")
        with self._sessions() as s:
            row = s.scalar(select(ApiKey).where(ApiKey.key_hash == h))
        p = Principal(row.name, row.role) if row is not None and row.revoked_at is None else None
        with self._lock:
            if len(self._cache) > 10_000:
                self._cache.clear()
            self._cache[h] = (now, p)
        return p
