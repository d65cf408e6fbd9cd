"""Typed domain errors and the one JSON error shape ``{"error": {"code", "message", "field"}}``, with
``errors`` (every field error, each ``{code, message, field}``) on a request with bad fields.

Every failure — a domain error raised by a service module, a request that fails validation, an HTTP
error from routing, or an unexpected exception — goes through :func:`handle_error`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from sqlalchemy.exc import InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as SATimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response

log = logging.getLogger("dcopilot.errors")


class DomainError(Exception):
    """Base of the service's typed errors; subclasses fix the HTTP status and the error code. ``errors``:
    every field error of the request (``{code, message, field}``) when there are several to report."""

    status_code = 400
    code = "bad_request"

    def __init__(
        self,
        message: str,
        field: str | None = None,
        *,
        code: str | None = None,
        errors: Sequence[dict[str, Any]] | None = None,
    ) -> None:
        super().__init__(message)
        self.message, self.field = message, field
        self.errors = list(errors) if errors is not None else None
        if code:
            self.code = code

    def detail(self) -> dict[str, Any]:
        """The ``error`` object of the response."""
        return error_detail(self.code, self.message, self.field, self.errors)


class InvalidInputError(DomainError):
    status_code, code = 422, "invalid_input"

    @classmethod
    def of(cls, problems: Sequence[tuple[str, str, str]], hint: str = "") -> InvalidInputError:
        """One error listing every ``(code, field, message)`` problem (see :func:`field_errors`)."""
        message, field, errors = field_errors(problems, hint)
        return cls(message, field, errors=errors)


def field_errors(
    problems: Sequence[tuple[str, str, str]], hint: str = ""
) -> tuple[str, str | None, list[dict[str, Any]]]:
    """(message, first field, errors) of several ``(code, field, message)`` problems: the message lists
    every problem (a BMS sending everything in the wrong unit sees them all in one round trip)."""
    errors = [{"code": c, "message": m, "field": f} for c, f, m in problems]
    listed = "; ".join(m for _, _, m in problems[:MESSAGE_PROBLEMS])
    if len(problems) > MESSAGE_PROBLEMS:
        listed += f"; and {len(problems) - MESSAGE_PROBLEMS} more in errors"
    head = f"{len(problems)} invalid fields: " if len(problems) > 1 else ""
    return head + listed + hint, (problems[0][1] if problems else None), errors


class OutsideEnvelopeError(DomainError):
    status_code, code = 422, "outside_envelope"


class NotFoundError(DomainError):
    status_code, code = 404, "not_found"


class ConflictError(DomainError):
    status_code, code = 409, "conflict"


class UnauthorizedError(DomainError):
    status_code, code = 401, "unauthorized"


class ForbiddenError(DomainError):
    status_code, code = 403, "forbidden"


class UnavailableError(DomainError):
    status_code, code = 503, "unavailable"


MESSAGE_PROBLEMS = 20  # problems spelled out in a message; `errors` lists them all
# appended to a 422 for bad readings: how to be served the fallback instead of a refusal
ON_INVALID_HINT = (
    '. To be served the fallback controller\'s setpoints instead of this 422, send "on_invalid": '
    '"fallback" with the request (or set DCOPILOT_ACTIONS_ON_INVALID=fallback)'
)


def error_detail(
    code: str, message: str, field: str | None = None, errors: Sequence[dict[str, Any]] | None = None
) -> dict[str, Any]:
    out: dict[str, Any] = {"code": code, "message": message, "field": field}
    if errors is not None:
        out["errors"] = list(errors)
    return out


def error_body(
    code: str, message: str, field: str | None = None, errors: Sequence[dict[str, Any]] | None = None
) -> dict[str, Any]:
    return {"error": error_detail(code, message, field, errors)}


def error_response(
    status: int,
    code: str,
    message: str,
    field: str | None = None,
    headers: dict[str, str] | None = None,
    errors: Sequence[dict[str, Any]] | None = None,
) -> Response:
    return Response(
        orjson.dumps(error_body(code, message, field, errors)),
        status_code=status,
        media_type="application/json",
        headers=headers,
    )


_HTTP_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    413: "too_large",
}


def _validation_message(first: dict[str, Any]) -> str:
    kind = first.get("type", "")
    if kind == "json_invalid":
        return "request body is not valid JSON"
    if kind == "finite_number":
        return "must be a finite number (NaN and Infinity are not allowed)"
    if kind == "extra_forbidden":
        return "unknown field"
    return str(first.get("msg", "invalid request"))


def _retry_after(request: Request) -> int:
    settings = getattr(request.app.state, "settings", None)
    return int(getattr(settings, "retry_after_s", 5))


def _cause(exc: BaseException) -> str:
    cause = exc.__cause__
    if isinstance(cause, UnicodeDecodeError):
        return f"not UTF-8: byte 0x{cause.object[cause.start]:02x} at offset {cause.start}"
    if isinstance(cause, RecursionError):
        return "nested too deeply"
    return type(cause).__name__


def _problem(err: Any) -> tuple[str, str, str]:
    """``(code, field, message)`` of one pydantic error."""
    loc = [str(p) for p in err.get("loc", ())]
    if loc and loc[0] in ("body", "query", "path"):
        loc = loc[1:]
    field = ".".join(loc)
    if err.get("type") == "json_invalid":
        field = ""  # the location is a character offset, not a field
    return str(err.get("type", "invalid")), field, f"{field or 'request'}: {_validation_message(err)}"


def validation_error_detail(errs: Sequence[Any]) -> dict[str, Any]:
    """``{code, message, field, errors}`` of schema errors: the message lists every bad field, ``errors``
    has one ``{code, message, field}`` per field."""
    problems = [_problem(e) for e in errs] or [("invalid", "", "request: invalid request")]
    message, field, errors = field_errors(problems)
    for e in errors:
        e["field"] = e["field"] or None
    return error_detail("invalid_request", message, field or None, errors)


async def handle_error(request: Request, exc: Exception) -> Response:
    """The one error handler: map any exception to the JSON error shape."""
    if isinstance(exc, DomainError):
        headers = {"WWW-Authenticate": "Bearer"} if exc.status_code == 401 else None
        if exc.status_code == 503:
            headers = {"Retry-After": str(_retry_after(request))}
        return error_response(exc.status_code, exc.code, exc.message, exc.field, headers, exc.errors)
    if isinstance(exc, OperationalError | InterfaceError | SATimeoutError):
        # the database refused, dropped or timed out: nothing was applied (the session rolled back)
        log.error("database error on %s %s: %s", request.method, request.url.path, type(exc).__name__)
        return error_response(
            503,
            "unavailable",
            f"the database is unavailable ({type(exc).__name__}); retry later",
            None,
            {"Retry-After": str(_retry_after(request))},
        )
    if isinstance(exc, RequestValidationError):
        d = validation_error_detail(exc.errors())
        return error_response(422, "invalid_request", d["message"], d["field"], errors=d["errors"])
    if isinstance(exc, StarletteHTTPException) and exc.status_code == 400 and exc.__cause__ is not None:
        # FastAPI's body parser failed outright (not UTF-8, nested too deeply for the JSON parser, ...):
        # the same contract error as any other malformed JSON
        return error_response(422, "invalid_request", f"request body is not valid JSON ({_cause(exc)})")
    if isinstance(exc, StarletteHTTPException):
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        return error_response(exc.status_code, code, str(exc.detail), None, getattr(exc, "headers", None))
    log.exception("unhandled error on %s %s", request.method, request.url.path)
    return error_response(500, "internal_error", "internal error; the request was not applied")


def install_error_handler(app: FastAPI) -> None:
    for exc_type in (
        DomainError,
        RequestValidationError,
        StarletteHTTPException,
        OperationalError,
        InterfaceError,
        SATimeoutError,
        Exception,
    ):
        app.add_exception_handler(exc_type, handle_error)
