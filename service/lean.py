"""Lean routes for the control path: declared like any FastAPI route, served without dependency solving.

FastAPI resolves a route's dependency tree on every request (here: settings, the service, two security
schemes, the principal, the role check); on the action path that costs more than the control step
itself. A :func:`lean_route` keeps the typed declaration (OpenAPI: parameters, body, responses, security)
and serves it with a plain ``async (Request) -> Response`` handler that does the same checks directly:
:func:`service.deps.authorize` for the key and role, :func:`parse_body` for the body (pydantic-core's
JSON parser, errors reported exactly as the schema validation of any other route).
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import BaseModel, TypeAdapter, ValidationError
from starlette.requests import Request
from starlette.responses import Response

M = TypeVar("M", bound=BaseModel)
Handler = Callable[[Request], Coroutine[Any, Any, Response]]


def lean_route(handler: Handler) -> type[APIRoute]:
    """An :class:`APIRoute` class whose requests go to ``handler`` (the endpoint only declares)."""

    class LeanRoute(APIRoute):
        def get_route_handler(self) -> Handler:
            return handler

    return LeanRoute


def parse_body(model: type[M], raw: bytes) -> M:
    """``model`` from a JSON body; a refusal is the same 422 ``invalid_request`` as a declared body's."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        raise RequestValidationError(_located(exc, "body")) from None


def parse_path(adapter: TypeAdapter[Any], request: Request, name: str) -> Any:
    try:
        return adapter.validate_python(request.path_params[name])
    except ValidationError as exc:
        raise RequestValidationError(_located(exc, "path", name)) from None


def _located(exc: ValidationError, *prefix: str) -> list[dict[str, Any]]:
    return [{**e, "loc": (*prefix, *e["loc"])} for e in exc.errors(include_url=False)]
