"""One log format for the service's own lines and uvicorn's (start-up, errors, access lines), with a
timestamp on each: text (``2026-12-25T07:00:00.123Z INFO dcopilot.audit: ...``) or JSON lines
(``DCOPILOT_LOG_FORMAT=json``: one object per line with ``time``, ``level``, ``logger``, ``message`` and the
structured fields of an audit or access line)."""

from __future__ import annotations

import json
import logging
import time
from typing import Any, Literal

from service.audit import AUDIT_KEY

LogFormat = Literal["text", "json"]
UVICORN = ("uvicorn", "uvicorn.error", "uvicorn.access")


def _timestamp(record: logging.LogRecord) -> str:
    t = time.gmtime(record.created)
    return time.strftime("%Y-%m-%dT%H:%M:%S", t) + f".{int(record.msecs):03d}Z"


def _access_fields(record: logging.LogRecord) -> dict[str, Any]:
    """uvicorn's access line arguments: (client, method, path, http version, status)."""
    args = record.args
    if record.name != "uvicorn.access" or not isinstance(args, tuple) or len(args) != 5:
        return {}
    client, method, path, _, status = args
    return {"client": client, "method": method, "path": path, "status": status}


class TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        line = f"{_timestamp(record)} {record.levelname} {record.name}: {record.getMessage()}"
        if record.exc_info:
            line += "\n" + self.formatException(record.exc_info)
        return line


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "time": _timestamp(record),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        out.update(getattr(record, AUDIT_KEY, None) or {})
        out.update(_access_fields(record))
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, ensure_ascii=False, default=str)


def formatter(fmt: LogFormat) -> logging.Formatter:
    return JsonFormatter() if fmt == "json" else TextFormatter()


def configure(fmt: LogFormat, level: int) -> None:
    """Root handler on stderr with the chosen format; uvicorn's loggers propagate to it (no handlers of
    their own), so its access lines look like every other line."""
    handler = logging.StreamHandler()
    handler.setFormatter(formatter(fmt))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level)
    for name in UVICORN:
        lg = logging.getLogger(name)
        lg.handlers[:] = []
        lg.propagate = True


def uvicorn_log_config() -> dict[str, Any]:
    """uvicorn's ``log_config``: keep the handlers :func:`configure` installed (no uvicorn formatters)."""
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "loggers": {name: {"handlers": [], "propagate": True} for name in UVICORN},
    }
