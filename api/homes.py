"""REST endpoints that create, load, import and delete whole homes (`POST /homes`, `PUT /homes/{home}/…`, `DELETE`).

Each needs the write right on the home it names, and checks everything before it writes, so a refused
request leaves the store as it was.
"""

from __future__ import annotations

from typing import Any, Optional

import pyoxigraph as ox
from fastapi import APIRouter, Depends, Path, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from semantic_twin.codec import Room
from semantic_twin.objects import ID_PATTERN
from semantic_twin.thor import thor_specs
from semantic_twin.world import World

from . import models as M
from .auth import Auth
from .errors import ApiError, error_responses
from .limits import json_body
from .objects import home_check, home_out, json_response

TURTLE_TYPES = ("text/turtle", "application/x-turtle")


class RoomIn(BaseModel):
    """A room of a new home."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)
    id: str = Field(pattern=ID_PATTERN, description="room id, unique in the home")
    cls: str = Field("Room", alias="class", pattern=ID_PATTERN, description="ontology class of the room")
    label: Optional[str] = Field(None, max_length=256, description="human-readable name")
    bounds: Optional[list[float]] = Field(
        None, min_length=4, max_length=4, description="floor rectangle (min x, min y, max x, max y), m, home frame; places objects in the room")


class HomeIn(BaseModel):
    """A new, empty home: its id, label and rooms."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True, populate_by_name=True,
                              json_schema_extra={"examples": [{
                                  "id": "flat2", "label": "Second flat",
                                  "rooms": [{"id": "kitchen", "class": "Room", "label": "Kitchen",
                                             "bounds": [-5.0, -5.0, 5.0, 5.0]}]}]})
    id: str = Field(pattern=ID_PATTERN, description="id of the new home: 1-128 letters, digits, '_' or '-', letter first")
    label: Optional[str] = Field(None, max_length=256, description="human-readable name")
    rooms: list[RoomIn] = Field(default_factory=list, max_length=256, description="the home's rooms")


class ThorIn(BaseModel):
    """AI2-THOR scene metadata (`event.metadata`); only `objects` is read, other keys are ignored."""

    model_config = ConfigDict(extra="ignore", json_schema_extra={"examples": [{"objects": [{
        "objectId": "Mug|+1.00|+0.90|-1.00", "objectType": "Mug",
        "axisAlignedBoundingBox": {"center": {"x": 1.0, "y": 0.95, "z": -1.0},
                                   "size": {"x": 0.1, "y": 0.1, "z": 0.1}}}]}]})
    objects: list[dict[str, Any]] = Field(max_length=100_000, description="AI2-THOR object metadata, one per object")


def homes_router(world: World, auth: Auth) -> APIRouter:
    """The whole-home write endpoints over `world`."""
    router = APIRouter(tags=["homes"])
    write = Depends(home_check(auth, "write", ""))
    HomeP = Path(..., pattern=ID_PATTERN, description="id of the home")
    writes = error_responses(400, 401, 403, 404, 405, 408, 409, 413, 415, 421, 422, 429, 503)

    @router.post("/homes", status_code=201, dependencies=[Depends(json_body)], response_model=M.HomeOut, responses=writes,
                 response_description="the new home")
    def create_home(body: HomeIn, request: Request) -> Response:
        """Create an empty home with its rooms (409 if the id is taken)."""
        auth.require(request, "write", body.id)
        if len({r.id for r in body.rooms}) != len(body.rooms):
            raise ApiError(422, "InvalidIdError", "two rooms share an id")
        rooms = [Room(r.id, r.cls, r.label, tuple(r.bounds) if r.bounds else None)  # type: ignore[arg-type]
                 for r in body.rooms]
        world.create_home(body.id, label=body.label, rooms=rooms)
        return json_response(home_out(world, body.id), 201)

    @router.put("/homes/{home}/scene", status_code=201, dependencies=[write], responses=writes, response_model=M.HomeOut,
                response_description="the home the scene created",
                openapi_extra={"requestBody": {"required": True, "content": {"text/turtle": {
                    "schema": {"type": "string"},
                    "example": "@prefix : <https://w3id.org/semantic-twin/household#> .\n"
                               "<https://w3id.org/semantic-twin/home/flat3> a :Home .\n"}}}})
    async def load_scene(request: Request, home: str = HomeP) -> Response:
        """Load a Turtle scene (one `:Home`, which must be this path's home) as a new home."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype not in TURTLE_TYPES:
            raise ApiError(415, "UnsupportedMediaType", f"send the scene as text/turtle, not {ctype or 'no Content-Type'}")
        data = await request.body()
        await run_in_threadpool(world.load_scene, data, home=home, fmt=ox.RdfFormat.TURTLE)
        return json_response(await run_in_threadpool(home_out, world, home), 201)

    @router.put("/homes/{home}/thor", dependencies=[write, Depends(json_body)], responses=writes, response_model=M.HomeOut,
                response_description="the home with the imported objects")
    def import_thor(body: ThorIn, home: str = HomeP) -> Response:
        """Import AI2-THOR objects into an existing, empty home (create it first with `POST /homes`)."""
        world.add_many(home, thor_specs(body.objects, world.ontology))
        return json_response(home_out(world, home))

    @router.delete("/homes/{home}", status_code=204, dependencies=[write], response_description="deleted; no body",
                   responses=error_responses(401, 403, 404, 405, 421, 422, 429, 503))
    def delete_home(home: str = HomeP) -> Response:
        """Delete a home and everything in it, its history included."""
        world.drop_home(home)
        return Response(status_code=204)

    return router


__all__ = ["homes_router"]
