"""Typed domain errors and the one JSON error shape ``{"error": {"code", "message", "field"}}``."""

from __future__ import annotations

from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response


class DomainError(Exception):
    status_code = 400
    code = "bad_request"

    def __init__(self, message: str, field: str | None = None, *, code: str | None = None) -> None:
        super().__init__(message)
        self.message, self.field = message, field
        if code:
            self.code = code


class InvalidInput(DomainError):
    status_code, code = 422, "invalid_input"


class OutsideEnvelope(DomainError):
    status_code, code = 422, "outside_envelope"


class NotFound(DomainError):
    status_code, code = 404, "not_found"


class Conflict(DomainError):
    status_code, code = 409, "conflict"


class Unauthorized(DomainError):
    status_code, code = 401, "unauthorized"


class Forbidden(DomainError):
    status_code, code = 403, "forbidden"


class Unavailable(DomainError):
    status_code, code = 503, "unavailable"


def error_body(code: str, message: str, field: str | None = None) -> dict[str, Any]:
    return {"error": {"code": code, "message": message, "field": field}}


def error_response(status: int, code: str, message: str, field: str | None = None, headers=None) -> Response:
    return Response(
        orjson.dumps(error_body(code, message, field)),
        status_code=status,
        media_type="application/json",
        headers=headers,
    )


def _loc(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc)


_HTTP_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
}


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(DomainError)
    async def _domain(request: Request, exc: DomainError) -> Response:
        headers = {"WWW-Authenticate": "Bearer"} if exc.status_code == 401 else None
        return error_response(exc.status_code, exc.code, exc.message, exc.field, headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> Response:
        errs = exc.errors()
        first = errs[0] if errs else {"loc": (), "msg": "invalid request"}
        loc = tuple(first.get("loc", ()))
        field = _loc(loc) or None
        msg = str(first.get("msg", "invalid request"))
        if first.get("type") == "json_invalid":
            msg = "request body is not valid JSON"
        elif first.get("type") in ("finite_number",):
            msg = "must be a finite number (NaN and Infinity are not allowed)"
        more = f" (+{len(errs) - 1} more)" if len(errs) > 1 else ""
        return error_response(422, "invalid_request", f"{field or 'request'}: {msg}{more}", field)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        return error_response(exc.status_code, code, str(exc.detail), None, getattr(exc, "headers", None))
