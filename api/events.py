"""The change stream: `GET /homes/{home}/events?after=&limit=` as a JSON page, or as Server-Sent Events.

With `Accept: text/event-stream` the same URL streams every event as it is committed (`id:` is the
event's seq, so a reconnecting client resumes after `Last-Event-ID`). Object history:
`GET /homes/{home}/objects/{oid}/history?from=&to=`.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator

from fastapi import APIRouter, Depends, Path, Query, Request
from fastapi.responses import Response, StreamingResponse
from starlette.concurrency import run_in_threadpool

from semantic_twin.errors import InvalidTimeError
from semantic_twin.events import Subscription
from semantic_twin.objects import ID_PATTERN
from semantic_twin.times import parse_time
from semantic_twin.world import World

from . import models as M
from .auth import Auth
from .errors import error_responses
from .objects import home_check, json_response

KEEPALIVE_S = 15.0
DISCONNECT_CHECK_S = 1.0
MAX_PAGE = 10_000


def events_router(world: World, auth: Auth, *, default_home: str) -> APIRouter:
    """The event page / stream and the object history routes over `world`."""
    router = APIRouter(tags=["events"])
    read = Depends(home_check(auth, "read", default_home))
    home_p = Path(..., pattern=ID_PATTERN, description="id of the home")
    reads = error_responses(400, 401, 403, 404, 421, 422, 429, 503)

    @router.get("/homes/{home}/events", dependencies=[read],
                response_model=M.EventsPage, response_description="a page of events (JSON), or the live stream",
                responses={200: {"content": {"text/event-stream": {"schema": {
                    "type": "string", "description": "Server-Sent Events: `id: <seq>`, `event: change`, `data: "
                                                     "<the event as JSON>`; a comment every 15 s keeps it open"}}}},
                           **reads})
    async def events(request: Request, home: str = home_p,
                     after: int = Query(0, ge=0, description="only events with a larger seq (the stream: unless Last-Event-ID "
                                                             "says where to resume)"),
                     limit: int = Query(100, ge=1, le=MAX_PAGE, description="at most this many events (the JSON page only)")) -> Response:
        """Committed events of the home in seq order: a page (JSON) or a live stream (text/event-stream)."""
        if "text/event-stream" not in request.headers.get("accept", ""):
            page = await run_in_threadpool(world.events, home, after=after, limit=limit)
            return json_response({"home": home, "events": [e.as_dict() for e in page],
                                  "last_seq": page[-1].seq if page else after})
        resume = request.headers.get("last-event-id", "").strip()
        start = int(resume) if resume.isdigit() else after
        loop, loop_thread = asyncio.get_running_loop(), threading.get_ident()
        wake = asyncio.Event()

        def notify() -> None:
            # On the loop's own thread (a WebSocket frame applied there) set it directly; from another thread
            # wake the loop once: an event queued while a wake is pending is drained with it.
            if threading.get_ident() == loop_thread:
                wake.set()
            elif not wake.is_set():
                loop.call_soon_threadsafe(wake.set)
        sub = await run_in_threadpool(world.subscribe, home, after=start, notify=notify)
        return StreamingResponse(_stream(request, sub, wake), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    @router.get("/homes/{home}/objects/{oid}/history", dependencies=[read], responses=reads,
                response_model=M.HistoryOut, response_description="the object's versions, oldest first")
    def history(home: str = home_p, oid: str = Path(..., pattern=ID_PATTERN, description="id of the object (it may since have been removed)"),
                t_from: str | None = Query(None, alias="from", description="versions from this time on: RFC 3339 or epoch "
                                                                          "seconds (default: the first)"),
                t_to: str | None = Query(None, alias="to", description="versions up to this time: RFC 3339 or epoch seconds "
                                                                    "(default: now)")) -> Response:
        """Every recorded version of an object between two times (null: removed then)."""
        t0 = parse_time(t_from, "from") if t_from is not None else None
        t1 = parse_time(t_to, "to") if t_to is not None else None
        if t0 is not None and t1 is not None and t1 < t0:
            raise InvalidTimeError(f"to ({t_to}) is before from ({t_from})")
        versions = world.history(home, oid, t0, t1)
        return json_response({"home": home, "object": oid, "versions": [
            {"time": t, "seq": seq, "object": o.as_dict() if o is not None else None} for t, seq, o in versions]})

    return router


async def _stream(request: Request, sub: Subscription, wake: asyncio.Event) -> AsyncIterator[bytes]:
    try:
        yield b"retry: 1000\n\n"
        checked = time.monotonic()
        while True:
            wake.clear()
            for event in sub.drain():
                yield event.sse_frame
            # Asking whether the client left costs a receive per call: once a second is enough to end a stream.
            if time.monotonic() - checked >= DISCONNECT_CHECK_S:
                if await request.is_disconnected():
                    return
                checked = time.monotonic()
            try:
                async with asyncio.timeout(KEEPALIVE_S):  # no task per wait, unlike wait_for
                    await wake.wait()
            except TimeoutError:
                yield b": keep-alive\n\n"
    finally:
        sub.close()
