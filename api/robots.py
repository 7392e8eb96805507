"""Robot state endpoints: `GET`/`PUT /homes/{home}/robots/{id}/state` and the telemetry WebSocket `…/state/ws`.

A state message is `{"time", "joints": {name: value}, "base": {"x", "y", "yaw"}}`, every field
optional. Bad messages answer 422 naming the joint and its limit; on the WebSocket they are answered
with one `{"error", "detail"}` message and the stream goes on.
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import APIRouter, Body, Depends, Path, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool
from starlette.requests import HTTPConnection

from semantic_twin.errors import TwinError
from semantic_twin.times import parse_time
from semantic_twin.world import World

from .errors import error_body, status_of

_ID = r"^[A-Za-z][A-Za-z0-9_\-]{0,127}$"
STATE_SCHEMA: dict[str, Any] = {
    "type": "object", "additionalProperties": False,
    "properties": {
        "time": {"description": "RFC 3339 or epoch seconds (default: the server's clock)",
                 "oneOf": [{"type": "number"}, {"type": "string"}]},
        "joints": {"type": "object", "additionalProperties": {"type": "number"},
                   "description": "URDF joint name → position (rad, or m for torso_lift_joint)"},
        "base": {"type": "object", "additionalProperties": False,
                 "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "yaw": {"type": "number"}}},
    },
}


def _json(data: Any, status: int = 200) -> Response:
    return Response(json.dumps(data, separators=(",", ":"), allow_nan=False), status_code=status,
                    media_type="application/json")


def robots_router(world: World, *, read: Callable[..., Awaitable[None]], write: Callable[..., Awaitable[None]],
                  check_write: Callable[[HTTPConnection], None]) -> APIRouter:
    """The robot-state routes over `world`; `check_write` vets a WebSocket handshake like a write request."""
    router = APIRouter(tags=["robots"])
    home_p = Path(..., pattern=_ID, description="home id")
    robot_p = Path(..., pattern=_ID, description="robot id (a Robot-class object of the home)")

    @router.get("/homes/{home}/robots/{rid}/state", dependencies=[Depends(read)])
    def get_state(home: str = home_p, rid: str = robot_p,
                  at: str | None = Query(None, description="RFC 3339 or epoch seconds: the state then")) -> Response:
        """The robot's joints, base pose, time and held object (now, or `at` a past time)."""
        return _json(world.robot_state(home, rid, at=parse_time(at, "at") if at is not None else None).as_dict())

    @router.put("/homes/{home}/robots/{rid}/state", dependencies=[Depends(write)],
                openapi_extra={"requestBody": {"content": {"application/json": {"schema": STATE_SCHEMA}}}})
    def put_state(body: Any = Body(...), home: str = home_p, rid: str = robot_p) -> Response:
        """Set some of the robot's joints, its base pose and the time; geometry and the held object follow."""
        return _json(world.set_robot_state(home, rid, body).as_dict())

    @router.websocket("/homes/{home}/robots/{rid}/state/ws")
    async def state_ws(websocket: WebSocket, home: str, rid: str) -> None:
        """A stream of state messages (telemetry); only refusals are answered."""
        try:
            check_write(websocket)
            await run_in_threadpool(world.robot_state, home, rid)
        except Exception as exc:  # noqa: BLE001 - the handshake is refused with the reason
            await websocket.accept()
            err = error_body(getattr(exc, "error", type(exc).__name__), str(getattr(exc, "detail", exc)))
            await websocket.send_text(json.dumps(err))
            await websocket.close(code=1008)
            return
        await websocket.accept()
        try:
            while True:
                text = await websocket.receive_text()
                try:
                    message = json.loads(text)
                    await run_in_threadpool(world.set_robot_state, home, rid, message)
                except ValueError as exc:
                    await websocket.send_text(json.dumps(error_body("InvalidJSON", str(exc))))
                except TwinError as exc:
                    if status_of(exc) >= 500:
                        raise
                    await websocket.send_text(json.dumps(error_body(type(exc).__name__, str(exc))))
        except WebSocketDisconnect:
            return

    return router
