"""Robot state endpoints: `GET`/`PUT /homes/{home}/robots/{id}/state` and the telemetry WebSocket `…/state/ws`.

A state message is `{"time", "joints": {name: value}, "base": {"x", "y", "yaw"}}`, every field
optional. Bad messages answer 422 naming the joint and its limit. On the WebSocket a frame is one message
or an array of them (a batch: one lock, sampled ones committed as usual); every frame is answered, with
`{"applied": n, "time"}` or `{"error", "detail", "status"}`, and the stream goes on.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, TypeVar

from fastapi import APIRouter, Body, Depends, Path, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from semantic_twin.errors import InvalidRobotStateError, TwinError
from semantic_twin.objects import ID_PATTERN
from semantic_twin.times import parse_time
from semantic_twin.world import World

from .auth import Auth
from .errors import error_body, error_responses, status_of
from .limits import json_body
from .objects import home_check, json_response
from .robot_models import RobotStateOut

T = TypeVar("T")
MAX_BATCH = 1000  # state messages in one WebSocket frame (10 s of 100 Hz telemetry)
STATE_SCHEMA: dict[str, Any] = {
    "type": "object", "additionalProperties": False,
    "properties": {
        "time": {"description": "RFC 3339 or epoch seconds (default: the server's clock)",
                 "oneOf": [{"type": "number"}, {"type": "string"}]},
        "joints": {"type": "object", "additionalProperties": {"type": "number"},
                   "description": "URDF joint name → position (rad, or m for torso_lift_joint)"},
        "base": {"type": "object", "additionalProperties": False,
                 "description": "the base pose in the home frame; coordinates not given are kept",
                 "properties": {"x": {"type": "number", "description": "x of the base, m, home frame"},
                                "y": {"type": "number", "description": "y of the base, m, home frame"},
                                "yaw": {"type": "number", "description": "heading of the base about z, rad"}}},
    },
}


async def promptly(world: World, fn: Callable[..., T], *args: Any) -> T:
    """fn(*args) right here on the event loop when the world is free this instant, else on the thread pool.

    A short step costs less than the pool's two thread hand-offs (twin CPU at 100 Hz telemetry: ~21 % →
    ~19 %, bench/robot_link.py), and the loop never waits behind a writer.
    """
    done, value = world.try_now(fn, *args)
    return value if done else await run_in_threadpool(fn, *args)  # type: ignore[return-value]


def robots_router(world: World, auth: Auth, *, default_home: str) -> APIRouter:
    """The robot-state routes over `world`; the WebSocket handshake needs the write right like a PUT."""
    router = APIRouter(tags=["robots"])
    read, write = Depends(home_check(auth, "read", default_home)), Depends(home_check(auth, "write", default_home))
    home_p = Path(..., pattern=ID_PATTERN, description="id of the home")
    robot_p = Path(..., pattern=ID_PATTERN, description="robot id (a Robot-class object of the home)")

    @router.get("/homes/{home}/robots/{rid}/state", dependencies=[read], response_model=RobotStateOut,
                response_description="the robot's state (now, or at `at`)",
                responses=error_responses(400, 401, 403, 404, 421, 422, 429, 503))
    async def get_state(home: str = home_p, rid: str = robot_p,
                        at: str | None = Query(None, description="RFC 3339 or epoch seconds: the state then")) -> Response:
        """The robot's joints, base pose, time and held object (now, or `at` a past time)."""
        if at is not None:  # a history lookup may load the home's history first: on the pool
            state = await run_in_threadpool(lambda: world.robot_state(home, rid, at=parse_time(at, "at")))
        else:
            state = await promptly(world, world.robot_state, home, rid)
        return json_response(state.as_dict())

    @router.put("/homes/{home}/robots/{rid}/state", dependencies=[write, Depends(json_body)],
                response_model=RobotStateOut, response_description="the robot's state after the message",
                responses=error_responses(400, 401, 403, 404, 413, 415, 421, 422, 429, 503),
                openapi_extra={"requestBody": {"content": {"application/json": {"schema": STATE_SCHEMA, "example": {
                    "joints": {"torso_lift_joint": 0.2, "arm_1_joint": 0.5}, "base": {"x": 3.3, "y": -2.0}}}}}})
    async def put_state(body: Any = Body(...), home: str = home_p, rid: str = robot_p) -> Response:
        """Set some of the robot's joints, its base pose and the time; geometry and the held object follow."""
        return json_response((await promptly(world, world.set_robot_state, home, rid, body)).as_dict())

    @router.websocket("/homes/{home}/robots/{rid}/state/ws")
    async def state_ws(websocket: WebSocket, home: str, rid: str) -> None:
        """A stream of state messages (telemetry): each frame one message or an array of up to MAX_BATCH
        (applied in order, refused whole), each answered with `{"applied", "time"}` or `{"error", "detail", "status"}`."""
        try:
            auth.require(websocket, "write", home)  # type: ignore[arg-type]  # headers are all it reads
            await run_in_threadpool(world.robot_state, home, rid)
        except Exception as exc:  # noqa: BLE001 - the handshake is refused with the reason
            await websocket.accept()
            err = error_body(getattr(exc, "error", type(exc).__name__), str(getattr(exc, "detail", exc)))
            await websocket.send_text(json.dumps({**err, "status": getattr(exc, "status", status_of(exc))}))
            await websocket.close(code=1008)
            return
        await websocket.accept()
        try:
            while True:
                text = await websocket.receive_text()
                try:
                    body = json.loads(text)
                    messages = body if isinstance(body, list) else [body]
                    if len(messages) > MAX_BATCH:
                        raise InvalidRobotStateError(f"a frame holds at most {MAX_BATCH} state messages, "
                                                     f"not {len(messages)}")
                    # Batches go to the pool: a long one must not hold the loop.
                    states = (await promptly(world, world.set_robot_states, home, rid, messages) if len(messages) == 1
                              else await run_in_threadpool(world.set_robot_states, home, rid, messages))
                    reply: dict[str, Any] = {"applied": len(states), "time": states[-1].time if states else None}
                except ValueError as exc:
                    reply = {**error_body("InvalidJSON", str(exc)), "status": 400}
                except TwinError as exc:
                    if status_of(exc) >= 500:
                        raise
                    reply = {**error_body(type(exc).__name__, str(exc)), "status": status_of(exc)}
                await websocket.send_text(json.dumps(reply))
        except WebSocketDisconnect:
            return

    return router
