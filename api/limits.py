"""Bounds on what one client can make the server hold: body size and read time, JSON bodies, anonymous
concurrency, header read time and open connections.

The ASGI middlewares here run below FastAPI; they answer with the same `{"error", "detail"}` body.
The connection-level bounds (header read timeout, connection cap) live in an h11 protocol of
uvicorn's, because a request whose head never completes never reaches an ASGI app.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import h11
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.h11_impl import H11Protocol

from starlette.requests import Request

from .errors import ApiError, error_bytes


@dataclass(frozen=True)
class Limits:
    """Every bound of the HTTP layer, with its default (docs/api.md, "Limits and security")."""

    max_body_bytes: int = 1 << 20
    body_timeout_s: float = 10.0
    header_timeout_s: float = 10.0
    max_connections: int = 256
    max_anonymous_requests: int = 64
    max_anonymous_queries: int = 4
    retry_after_s: int = 1


async def send_error(send: Send, status: int, error: str, detail: str,
                     headers: Mapping[str, str] | None = None) -> None:
    """Answer from below the framework with the API's error body, and close the connection."""
    body = error_bytes(error, detail)
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
           (b"connection", b"close")]
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})


def _replay(messages: list[Message], then: Receive | None = None) -> Receive:
    queue = list(messages)

    async def receive() -> Message:
        if queue:
            return queue.pop(0)
        if then is not None:
            return await then()
        return {"type": "http.disconnect"}

    return receive


def _header(scope: Scope, name: bytes) -> str | None:
    for k, v in scope.get("headers", ()):
        if k == name:
            return v.decode("latin-1")
    return None


class _DuplicateKey(ValueError):
    pass


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _is_json(ctype: str) -> bool:
    media = ctype.split(";")[0].strip().lower()
    return media == "application/json" or (media.startswith("application/") and media.endswith("+json"))


class BodyGuard:
    """Read the whole request body within `body_timeout_s` and `max_body_bytes` (else 408 / 413)."""

    def __init__(self, app: ASGIApp, limits: Limits = Limits()) -> None:
        self.app, self.limits = app, limits

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limits.max_body_bytes
        announced = _header(scope, b"content-length")
        if announced is not None and announced.strip().isdigit() and int(announced) > limit:
            await send_error(send, 413, "PayloadTooLarge", f"request body over {limit} bytes")
            return
        chunks, size, more = [], 0, True
        deadline = time.monotonic() + self.limits.body_timeout_s
        while more:
            try:
                async with asyncio.timeout(max(0.0, deadline - time.monotonic())):  # no task, unlike wait_for
                    message = await receive()
            except asyncio.TimeoutError:
                await send_error(send, 408, "RequestTimeout",
                                 f"the request body did not arrive within {self.limits.body_timeout_s:g} s")
                return
            if message["type"] != "http.request":
                await self.app(scope, _replay([message]), send)
                return
            body = message.get("body", b"")
            size += len(body)
            if size > limit:
                await send_error(send, 413, "PayloadTooLarge", f"request body over {limit} bytes")
                return
            chunks.append(body)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        await self.app(scope, _replay([{"type": "http.request", "body": body, "more_body": False}], receive), send)


async def json_body(request: Request) -> None:
    """A dependency of the JSON endpoints: a JSON media type (else 415) and no key given twice (else 400)."""
    ctype = request.headers.get("content-type", "")
    if not _is_json(ctype):
        raise ApiError(415, "UnsupportedMediaType", f"send the body as application/json, not {ctype or 'no Content-Type'}")
    try:
        json.loads(await request.body(), object_pairs_hook=_no_duplicates)
    except _DuplicateKey as exc:
        raise ApiError(400, "DuplicateKey", f"the JSON body gives the key {exc} twice") from None
    except ValueError:
        pass  # malformed JSON: FastAPI's validation answers it (422, with the position)


class AnonymousLimit:
    """At most `max_anonymous_requests` anonymous requests (no Authorization header) in flight, and at most
    `max_anonymous_queries` of them at /sparql; past either, 429 with Retry-After."""

    def __init__(self, app: ASGIApp, limits: Limits = Limits()) -> None:
        self.app, self.limits = app, limits
        self.requests = 0
        self.queries = 0

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or _header(scope, b"authorization") is not None:
            await self.app(scope, receive, send)
            return
        query = scope["path"].startswith("/sparql")
        if self.requests >= self.limits.max_anonymous_requests or (
                query and self.queries >= self.limits.max_anonymous_queries):
            what = (f"{self.limits.max_anonymous_queries} SPARQL requests" if query
                    else f"{self.limits.max_anonymous_requests} requests")
            await send_error(send, 429, "TooManyRequests",
                             f"anonymous clients may have at most {what} in flight; retry later or send a token",
                             {"Retry-After": str(self.limits.retry_after_s)})
            return
        # The event loop is one thread: these counters need no lock.
        self.requests += 1
        self.queries += query
        try:
            await self.app(scope, receive, send)
        finally:
            self.requests -= 1
            self.queries -= query


def guarded_h11(limits: Limits) -> type[H11Protocol]:
    """uvicorn's h11 protocol with a request-head read timeout and a cap on open connections."""

    overload = error_bytes("ServiceUnavailable", f"the server holds its maximum of {limits.max_connections} "
                                                 "connections; retry later")
    overload_response = (b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: 1\r\n"
                         b"connection: close\r\ncontent-length: " + str(len(overload)).encode() + b"\r\n\r\n" + overload)

    class GuardedH11(H11Protocol):
        """Closes a connection whose request head is not complete `header_timeout_s` after it became due."""

        _head_timer: asyncio.TimerHandle | None = None

        def connection_made(self, transport: Any) -> None:  # type: ignore[override]
            super().connection_made(transport)
            if len(self.connections) > limits.max_connections:
                transport.write(overload_response)
                transport.close()
                return
            self._arm()

        def _arm(self) -> None:
            self._disarm()
            self._head_timer = self.loop.call_later(limits.header_timeout_s, self._head_timeout)

        def _disarm(self) -> None:
            if self._head_timer is not None:
                self._head_timer.cancel()
                self._head_timer = None

        def _head_timeout(self) -> None:
            # Still waiting for a request head (a request in progress is the body timeout's business).
            if self.conn.their_state is h11.IDLE and not self.transport.is_closing():
                self.transport.close()

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            if self.conn.their_state is not h11.IDLE:
                self._disarm()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if not self.transport.is_closing():
                self._arm()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

    return GuardedH11


__all__ = ["AnonymousLimit", "BodyGuard", "Limits", "guarded_h11", "json_body", "send_error"]
