"""Engine and session factory, with timeouts so that no database call can wait for ever.

SQLite gets WAL, synchronous=NORMAL, foreign keys and a busy timeout (the statement timeout).
PostgreSQL gets ``connect_timeout`` and a server-side ``statement_timeout``; a pool checkout waits at most
the connect timeout. A *frozen* server (SIGSTOP, a hung host) answers no timeout at all: that case is
handled above the driver (:mod:`service.db.monitor`), which is why nothing on the event loop touches it.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.pool import StaticPool


def is_sqlite(url: str) -> bool:
    return url.startswith("sqlite")


def make_engine(url: str, connect_timeout_s: float = 2.0, statement_timeout_s: float = 5.0) -> Engine:
    if is_sqlite(url):
        memory = url in ("sqlite://", "sqlite:///:memory:") or "mode=memory" in url
        engine = create_engine(
            url,
            connect_args={"check_same_thread": False, "timeout": statement_timeout_s},
            poolclass=StaticPool if memory else None,
        )
        busy_ms = int(statement_timeout_s * 1000)

        @event.listens_for(engine, "connect")
        def _pragmas(
            dbapi_conn: Any, _record: Any
        ) -> None:  # pragma: no cover - exercised by every sqlite test
            cur = dbapi_conn.cursor()
            if not memory:
                cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute(f"PRAGMA busy_timeout={busy_ms}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.close()

        return engine
    options = make_url(url).query.get("options", "")
    if isinstance(options, tuple):
        options = " ".join(options)
    options = f"{options} -c statement_timeout={int(statement_timeout_s * 1000)}".strip()
    return create_engine(
        url,
        pool_pre_ping=True,
        pool_size=5,
        max_overflow=10,
        pool_timeout=connect_timeout_s,
        connect_args={"connect_timeout": max(1, math.ceil(connect_timeout_s)), "options": options},
    )


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)
