"""The control path's front door: the two action routes served ahead of the app's middleware stack.

Per action the stack above the route (Starlette's error and exception middlewares, the request guard, the
HTTP metrics and security headers, each wrapping ``send``; the router trying its routes; a ``Request``
object) cost about as much CPU as the control step itself. :class:`ControlFastPath` sits outermost and
serves the common case of ``POST /v1/zones/{zone_id}/actions`` and ``POST /v1/actions/batch`` directly:
a ``Content-Length`` within ``DCOPILOT_MAX_BODY_BYTES``, a key known from memory that may control (or auth
disabled), a zone id already validated once, and (single step) a body that validates. It does what the
stack does for such a request: the same handler code (:mod:`service.actions.routes`), the same error
mapping (:func:`service.errors.handle_error`, the request guard's 500), the same response headers and the
same ``http_requests`` / ``http_latency`` series.

Everything else (no length, a key to look up in the database, a refusal before the handler, a new zone
segment, an invalid single-step body) goes down the usual stack, with the body replayed when it was read,
so every refusal is produced by the one code that owns it.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import orjson
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from sqlalchemy.exc import InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as SATimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import Request
from starlette.types import ASGIApp, Receive, Scope, Send

from service.actions.routes import ACTION_TEMPLATE, BATCH_TEMPLATE, batch_body, known_zone_id
from service.actions.schemas import ActionRequest
from service.auth import Permission
from service.errors import DomainError, handle_error
from service.middleware import SECURITY_HEADERS, header, presented_key, replay, secured, send_error

log = logging.getLogger("dcopilot.errors")
_ZONES, _ACTIONS = "/v1/zones/", "/actions"
_OK_HEADERS = ((b"content-type", b"application/json"), *SECURITY_HEADERS)
# what the app's exception middleware maps with handle_error (anything else reaches the guard: its 500)
_MAPPED = (
    DomainError, RequestValidationError, StarletteHTTPException, OperationalError, InterfaceError,
    SATimeoutError,
)  # fmt: skip


class ControlFastPath:
    """Pure ASGI, outermost: the action routes' common case served directly, the rest passed to ``app``;
    every request but a batch counted as interactive while in flight (:mod:`service.actions.priority`)."""

    def __init__(self, app: ASGIApp, service: Any) -> None:
        self.app, self.service = app, service  # service: the FastAPI app (its state is set at start-up)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        actions = getattr(self.service.state, "actions", None)  # set at start-up
        if scope["type"] != "http" or scope["path"] == BATCH_TEMPLATE or actions is None:
            await self._route(scope, receive, send)
            return
        actions.foreground.enter()  # an interactive request: batches give way until it is answered
        try:
            await self._route(scope, receive, send)
        finally:
            actions.foreground.leave()

    async def _route(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "POST" or scope.get("root_path"):
            await self.app(scope, receive, send)
            return
        path: str = scope["path"]
        if path == BATCH_TEMPLATE:
            zone_id = None
        elif path.startswith(_ZONES) and path.endswith(_ACTIONS):
            zone_id = known_zone_id(path[len(_ZONES) : -len(_ACTIONS)])
            if zone_id is None:  # a new segment (validated and cached by the route) or not a zone id
                await self.app(scope, receive, send)
                return
        else:
            await self.app(scope, receive, send)
            return
        if not self._admissible(scope):
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        body = await self._read(receive)
        if body is None:  # the client went away: counted as the stack counts it (no response)
            self._count("unmatched", 500, t0)
            return
        await self._serve(scope, receive, send, zone_id, body, t0)

    def _admissible(self, scope: Scope) -> bool:
        """What the request guard and the route's role check would let through without a database."""
        state = self.service.state
        settings = state.settings
        length = header(scope, b"content-length")
        if length is None or not length.isdigit() or int(length) > settings.max_body_bytes:
            return False
        if settings.auth_disabled:
            return True
        key = presented_key(scope)
        principal = state.authenticator.cached(key) if key is not None else None
        return principal is not None and principal.can(Permission.CONTROL)

    @staticmethod
    async def _read(receive: Receive) -> bytes | None:
        chunks: list[bytes] = []
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    async def _serve(
        self, scope: Scope, receive: Receive, send: Send, zone_id: str | None, body: bytes, t0: float
    ) -> None:
        actions = self.service.state.actions
        try:
            if zone_id is None:
                out = await batch_body(actions, body)
                template = BATCH_TEMPLATE
            else:
                try:
                    req = ActionRequest.model_validate_json(body)
                except ValidationError:  # the route refuses it, with its one 422
                    await self.app(scope, replay(body, receive), send)
                    return
                out = orjson.dumps(await actions.serve(zone_id, req))
                template = ACTION_TEMPLATE
        except Exception as exc:
            await self._fail(scope, receive, send, exc, zone_id, t0)
            return
        await send(
            {
                "type": "http.response.start",
                "status": 200,
                "headers": [(b"content-length", str(len(out)).encode()), *_OK_HEADERS],
            }
        )
        await send({"type": "http.response.body", "body": out})
        self._count(template, 200, t0)

    async def _fail(
        self, scope: Scope, receive: Receive, send: Send, exc: Exception, zone_id: str | None, t0: float
    ) -> None:
        """The stack's answer to a handler's exception: its handler's response, or the guard's 500."""
        template = BATCH_TEMPLATE if zone_id is None else ACTION_TEMPLATE
        out = secured(send)
        if isinstance(exc, _MAPPED):
            response = await handle_error(Request(scope, receive), exc)
            await response(scope, receive, out)
            self._count(template, response.status_code, t0)
            return
        log.exception("unhandled error on %s %s", scope["method"], scope["path"], exc_info=exc)
        await send_error(
            out, 500, "internal_error", "internal error; the request was not applied", close=False
        )
        self._count(template, 500, t0)

    def _count(self, template: str, status: int, t0: float) -> None:
        """The HTTP metrics middleware's two series (the children cached by :class:`ServiceMetrics`, which
        a restart of the app's lifespan replaces: so they are not held here)."""
        m = self.service.state.metrics
        m.child(m.http_requests, template, "POST", str(status)).inc()
        m.child(m.http_latency, template).observe(time.perf_counter() - t0)
