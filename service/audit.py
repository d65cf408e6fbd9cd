"""The audit log: one structured line per operator-visible change (who, what, why, and where).

Domain services call :func:`record` (or :func:`after_commit`, so that a change that rolls back logs
nothing) with the event name, the actor, the reason and the fields that locate the change (zone,
revision, ...). The line goes to the ``dcopilot.audit`` logger at INFO: ``audit <event> actor=... reason=...
zone=...`` in the text format; in JSON lines (``DCOPILOT_LOG_FORMAT=json``) the same fields are keys of the
object (:mod:`service.logs`). The database keeps the durable record (revisions, trust and zone events);
this is the stream an SIEM or a log search reads.
"""

from __future__ import annotations

import json
import logging
from typing import Any

from sqlalchemy.orm import Session

from service.db import unit_of_work

log = logging.getLogger("dcopilot.audit")
log.setLevel(logging.INFO)  # quiet admin commands log at WARNING; their audit lines still show
AUDIT_KEY = "audit"  # the LogRecord attribute holding the structured fields


def _text(value: Any) -> str:
    if isinstance(value, str) and value and not any(c.isspace() or c in "\"'=" for c in value):
        return value
    return json.dumps(value, ensure_ascii=False, default=str)


def record(event: str, actor: str, reason: str = "", *, level: int = logging.INFO, **fields: Any) -> None:
    """Log one audit line: ``event`` (e.g. ``spec.posted``), who, why and where."""
    data = {"event": event, "actor": actor, "reason": reason, **fields}
    message = "audit " + event + "".join(f" {k}={_text(v)}" for k, v in data.items() if k != "event")
    log.log(level, message, extra={AUDIT_KEY: data})


def after_commit(session: Session, event: str, actor: str, reason: str = "", **fields: Any) -> None:
    """:func:`record` once ``session`` commits (nothing if it rolls back)."""
    unit_of_work.after_commit(session, lambda: record(event, actor, reason, **fields))
