"""One commit point per request: the request's session is committed (or rolled back) in one place only,
and work that must follow a successful commit (serving a new policy in this process, counting it) is
registered here instead of being run by the service code after a commit of its own."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator

from sqlalchemy.orm import Session, sessionmaker

log = logging.getLogger("dcopilot.db")
_HOOKS = "dcopilot_after_commit"


def after_commit(session: Session, fn: Callable[[], None]) -> None:
    """Run ``fn`` once ``session`` has committed; dropped if it rolls back."""
    session.info.setdefault(_HOOKS, []).append(fn)


def unit_of_work(sessions: sessionmaker[Session]) -> Iterator[Session]:
    """Yield a session; commit when the caller returns, roll back when it raises, then run the
    :func:`after_commit` hooks. A failing hook is logged, not raised: the change is committed, and every
    process (this one included) also picks it up through the zone version probe."""
    session = sessions()
    try:
        yield session
        session.commit()
    except BaseException:
        session.info.pop(_HOOKS, None)
        session.rollback()
        raise
    finally:
        hooks = session.info.pop(_HOOKS, [])
        session.close()
    for fn in hooks:
        try:
            fn()
        except Exception:
            log.exception("after-commit hook %r failed (the change is committed)", fn)
