"""Request guard (pure ASGI): body-size limit, cheap refusal of unauthenticated writes, a kept-alive 500.

Runs before routing, so a hostile request costs the service almost nothing:

1. A body larger than ``DCOPILOT_MAX_BODY_BYTES`` is refused with 413 ``too_large``: at once from its
   ``Content-Length``, or as soon as a chunked body passes the limit while streaming (never buffered
   beyond the limit). The connection is then closed (``Connection: close``) because the rest of the body
   is not read.
2. A request with a body but no API key (or an unknown one) is refused with 401 before the body is read.
3. An unexpected exception becomes the documented 500 ``internal_error`` *without* tearing down the
   keep-alive connection (the exception is logged and not re-raised, so the client's next request works).

The body of a write is read here (bounded) and replayed to the app in one message.
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable

import orjson
from starlette.concurrency import run_in_threadpool
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.auth import missing_key_message
from service.errors import error_body

log = logging.getLogger("dcopilot.errors")
BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def header(scope: Scope, name: bytes) -> bytes | None:
    for k, v in scope["headers"]:
        if k == name:
            return v
    return None


def _text(value: bytes | None) -> str | None:
    return value.decode("latin-1") if value is not None else None


def presented_key(scope: Scope) -> str | None:
    """The API key of ``Authorization: Bearer <key>`` or ``X-API-Key: <key>``, if any."""
    key = header(scope, b"x-api-key")
    if key:
        return key.decode("latin-1")
    auth = header(scope, b"authorization")
    if auth:
        scheme, _, cred = auth.decode("latin-1").partition(" ")
        if scheme.lower() == "bearer" and cred.strip():
            return cred.strip()
    return None


async def send_error(
    send: Send, status: int, code: str, message: str, *, close: bool, extra: dict[str, str] | None = None
) -> None:
    body = orjson.dumps(error_body(code, message))
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    if close:
        headers.append((b"connection", b"close"))
    for k, v in (extra or {}).items():
        headers.append((k.lower().encode(), v.encode()))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


class RequestGuard:
    def __init__(
        self,
        app: ASGIApp,
        max_body_bytes: int,
        authenticate: Callable[[str], object | None] | None,
        cached_principal: Callable[[str], object | None] | None = None,
    ) -> None:
        """``authenticate(key)`` returns a principal or None (None for ``authenticate``: auth disabled);
        ``cached_principal(key)`` answers from memory only (no DB), so known keys skip the thread hop."""
        self.app, self.max_body = app, max_body_bytes
        self.authenticate, self.cached = authenticate, cached_principal

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if scope["method"] in BODY_METHODS:
            refused = await self._refuse_early(scope, send)
            if refused:
                return
            body = await self._read_body(receive, send)
            if body is None:
                return
            receive = replay(body, receive)
        await self._run_keeping_connection(scope, receive, send)

    async def _refuse_early(self, scope: Scope, send: Send) -> bool:
        length = header(scope, b"content-length")
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                await send_error(send, 400, "invalid_request", "Content-Length is not a number", close=True)
                return True
            if n > self.max_body:
                await self._too_large(send)
                return True
        if self.authenticate is None:
            return False
        key = presented_key(scope)
        if key is None:
            await send_error(
                send,
                401,
                "unauthorized",
                missing_key_message(_text(header(scope, b"authorization"))),
                close=True,
                extra={"WWW-Authenticate": "Bearer"},
            )
            return True
        principal = self.cached(key) if self.cached is not None else None
        if principal is None:
            principal = await run_in_threadpool(self.authenticate, key)
        if principal is None:
            await send_error(
                send,
                401,
                "unauthorized",
                "the API key is unknown or revoked",
                close=True,
                extra={"WWW-Authenticate": "Bearer"},
            )
            return True
        return False

    async def _read_body(self, receive: Receive, send: Send) -> bytes | None:
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                chunks.clear()
                await self._too_large(send)
                return None
            chunks.append(chunk)
            if not message.get("more_body", False):
                return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    async def _too_large(self, send: Send) -> None:
        await send_error(
            send,
            413,
            "too_large",
            f"request body larger than {self.max_body} bytes (DCOPILOT_MAX_BODY_BYTES); split it "
            "into several requests",
            close=True,
        )

    async def _run_keeping_connection(self, scope: Scope, receive: Receive, send: Send) -> None:
        started = False

        async def send_tracking(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, send_tracking)
        except Exception:
            if started:
                raise  # the response is half sent: only closing the connection is honest
            log.exception("unhandled error on %s %s", scope["method"], scope["path"])
            await send_error(
                send, 500, "internal_error", "internal error; the request was not applied", close=False
            )


def replay(body: bytes, receive: Receive) -> Callable[[], Awaitable[Message]]:
    """``receive`` that first hands out ``body`` (already read) as the whole request body."""
    sent = False

    async def replayed() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replayed


SECURITY_HEADERS = ((b"cache-control", b"no-store"), (b"x-content-type-options", b"nosniff"))
_SECURITY_NAMES = frozenset(k for k, _ in SECURITY_HEADERS)


def secured(send: Send) -> Send:
    """``send`` with :class:`SecurityHeaders`' headers added to the response start."""

    async def send_with_headers(message: Message) -> None:
        if message["type"] == "http.response.start":
            headers = list(message.get("headers", ()))
            present = {k.lower() for k, _ in headers} & _SECURITY_NAMES
            headers.extend(h for h in SECURITY_HEADERS if h[0] not in present)
            message = {**message, "headers": headers}
        await send(message)

    return send_with_headers


class SecurityHeaders:
    """Pure-ASGI middleware: every response gets ``X-Content-Type-Options: nosniff``; a response that sets no
    ``Cache-Control`` (the API's data, errors, metrics) gets ``no-store``, so no proxy or browser cache keeps
    zone data or key listings. Pages and packaged files set their own (``no-cache``, revalidated)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        await self.app(scope, receive, secured(send))
