"""REST endpoints for homes, objects and the planning questions (`/homes…`, `/objects…`, `/heatable`, …).

Home addressing: every endpoint lives under `/homes/{home}/…`; the same endpoints without the
`/homes/{home}` prefix address the default home. Handlers are plain `def`s, so FastAPI runs them
in its thread pool and a slow call never blocks the event loop.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
from collections.abc import Callable
from typing import Any

from fastapi import APIRouter, Depends, Path, Query, Request
from fastapi.responses import Response

from semantic_twin.errors import TwinError
from semantic_twin.objects import ID_PATTERN, Pose, Size, TwinObject
from semantic_twin.times import parse_time
from semantic_twin.world import World

from . import models as M
from .auth import Auth
from .errors import ApiError, error_responses
from .filters import AT_DOC, FILTER_DOC, parse_filters
from .limits import json_body

def json_response(data: Any, status: int = 200) -> Response:
    """JSON without FastAPI's generic encoder (the world's dicts are already JSON-ready)."""
    return Response(json.dumps(data, separators=(",", ":"), allow_nan=False), status_code=status,
                    media_type="application/json")


def _objs(objects: list[TwinObject]) -> list[dict[str, Any]]:
    return [o.as_dict() for o in objects]


def _changes_anything(current: TwinObject, changes: dict[str, Any]) -> bool:
    """Whether a PATCH's fields (None: not given) differ from the object as it is."""
    fields = {"pose": Pose, "size": Size}
    for name, value in changes.items():
        if value is None:
            continue
        if name in fields:
            try:
                value = fields[name](**{**dataclasses.asdict(getattr(current, name)), **value})
            except TwinError:
                return True  # invalid: let the world refuse it with its own message
        if name == "state":
            if any(current.state.get(k, _MISSING) != v for k, v in value.items()):
                return True
        elif getattr(current, name) != value:
            return True
    return False


_MISSING = object()


def home_out(world: World, home: str) -> dict[str, Any]:
    """A home as REST returns it: id, label, rooms and object count."""
    rooms = [{"id": r.id, "class": r.cls, "label": r.label, "bounds": list(r.bounds) if r.bounds else None}
             for r in world.rooms(home)]
    return {"id": home, "label": world.home_label(home), "rooms": rooms, "objects": len(world.objects(home))}


def home_check(auth: Auth, right: str, default_home: str) -> Callable[[Request], Any]:
    """A dependency: the caller holds `right` on the request's home (the path's, else the default)."""

    # async: a plain check needs no thread-pool hop (sync dependencies each take one)
    async def check(request: Request) -> None:
        auth.require(request, right, request.path_params.get("home", default_home))

    return check


def objects_router(world: World, auth: Auth, *, default_home: str) -> APIRouter:
    """The homes, objects and planning endpoints over `world`."""
    router = APIRouter()
    read, write = Depends(home_check(auth, "read", default_home)), Depends(home_check(auth, "write", default_home))
    reads = error_responses(400, 401, 403, 404, 405, 421, 422, 429, 503)
    writes = error_responses(400, 401, 403, 404, 405, 408, 409, 413, 415, 421, 422, 429, 503)

    def route(method: str, path: str, fn: Callable[..., Any], *, deps: Any, links: tuple[str, ...] = (),
              **kw: Any) -> None:
        """Register `fn` at `/homes/{home}{path}` and, for the default home, at `{path}`.

        `links`: operations the created object's id feeds (OpenAPI links, for stateful clients and fuzzers).
        """
        name = fn.__name__
        deps = [deps, Depends(json_body)] if method in ("POST", "PATCH") else [deps]
        code = str(kw.get("status_code", 200))
        extra = kw.pop("openapi_extra", {})

        def linked(suffix: str, home: dict[str, str]) -> dict[str, Any]:
            if not links:
                return {"openapi_extra": extra} if extra else {}
            return {"openapi_extra": {**extra, "responses": {code: {"links": {
                op: {"operationId": op + suffix, "parameters": {**home, "oid": "$response.body#/id"}}
                for op in links}}}}}

        router.add_api_route("/homes/{home}" + path, fn, methods=[method], dependencies=deps,
                             operation_id=f"{name}_in_home", **kw, **linked("_in_home", {"home": "$request.path.home"}))
        sig = inspect.signature(fn)

        def shortcut(**kwargs: Any) -> Any:
            return fn(home=default_home, **kwargs)

        shortcut.__signature__ = sig.replace(parameters=[p for p in sig.parameters.values() if p.name != "home"])  # type: ignore[attr-defined]
        shortcut.__name__ = name
        shortcut.__doc__ = (fn.__doc__ or "") + f"\n\nShortcut for the default home ({default_home})."
        router.add_api_route(path or "/", shortcut, methods=[method], dependencies=deps, operation_id=name, **kw,
                             **linked("", {}))

    HomeP = Path(..., pattern=ID_PATTERN, description="id of the home (GET /homes lists them)")
    IdP = Path(..., pattern=ID_PATTERN, description="id of the object in that home")

    @router.get("/health", response_model=M.HealthOut, tags=["service"], responses=error_responses(503),
                response_description="the service and its store answer")
    def health() -> Response:
        """Liveness and store reachability (never needs a token)."""
        try:
            n = len(world.homes())
        except TwinError as exc:
            return json_response({"status": "degraded", "store": str(exc), "homes": 0}, 503)
        return json_response({"status": "ok", "store": type(world.store).__name__, "homes": n})

    @router.get("/homes", response_model=M.HomesOut, tags=["homes"], responses=reads,
                response_description="the default home and the ids of the homes the caller may read")
    def list_homes(request: Request) -> Response:
        """Ids of every home in the store (a scoped token sees its own)."""
        who = auth.reader(request)
        homes = world.homes() if who.homes is None else [h for h in world.homes() if h in who.homes]
        return json_response({"default": default_home, "homes": homes})

    def get_home(home: str = HomeP) -> Response:
        """A home: label, rooms and object count."""
        return json_response(home_out(world, home))

    router.add_api_route("/homes/{home}", get_home, methods=["GET"], dependencies=[read], tags=["homes"],
                         response_model=M.HomeOut, responses=reads,
                         response_description="the home")

    def list_objects(request: Request, home: str = HomeP) -> Response:
        """Objects matching every filter, ordered by id; state filters are `name=value` (e.g. `isOpen=false`)."""
        f = parse_filters(request)
        source = world.at(home, f["at"]) if "at" in f else world
        found = source.objects(home, affordance=f.get("affordance"), cls=f.get("class"), room=f.get("room"),
                              state=f["state"], inside=f.get("inside"), on_top_of=f.get("onTopOf"),
                              near=f.get("near"))
        offset = f.get("offset", 0)
        limit = f.get("limit")
        page = found[offset: None if limit is None else offset + limit]
        return json_response({"home": home, "total": len(found), "objects": _objs(page)})

    route("GET", "/objects", list_objects, deps=read, response_model=M.ObjectsPage, tags=["objects"], responses=reads,
          response_description="the page of matching objects and how many match",
          openapi_extra={"parameters": FILTER_DOC})

    def get_object(home: str = HomeP, oid: str = IdP,
                   at: str | None = Query(None, max_length=64, description=AT_DOC["description"])) -> Response:
        """One object (types include inferred ones; relations and thermal links are derived), now or `at` a time."""
        source = world.at(home, parse_time(at, "at")) if at is not None else world
        return json_response(source.get(home, oid).as_dict())

    route("GET", "/objects/{oid}", get_object, deps=read, response_model=M.ObjectOut, tags=["objects"],
          responses=reads, response_description="the object, with its derived types, relations and thermal links")

    def create_object(body: M.ObjectIn, home: str = HomeP) -> Response:
        """Add an object; derived fields in the body (types, relations, …) are ignored and recomputed."""
        o = world.add(home, id=body.id, cls=body.cls, pose=body.pose.model_dump(), size=body.size.model_dump(),
                      state=body.state, mass_kg=body.mass, material=body.material, room=body.room,
                      label=body.label, source="rest")
        return json_response(o.as_dict(), 201)

    route("POST", "/objects", create_object, deps=write, response_model=M.ObjectOut, status_code=201,
          tags=["objects"], responses=writes, response_description="the object as created, derived fields included",
          links=("get_object", "patch_object", "delete_object"))

    def patch_object(body: M.ObjectPatch, home: str = HomeP, oid: str = IdP) -> Response:
        """Change pose, size, states (merged), mass, material, room or label; relations are re-derived.

        A body that changes nothing (`{}`, or the object as it is) writes nothing.
        """
        current = world.get(home, oid)
        if body.id is not None and body.id != oid:
            raise ApiError(422, "InvalidIdError", f"the body's id {body.id!r} is not the path's {oid!r}")
        if body.cls is not None and body.cls != current.cls:
            raise ApiError(422, "UnknownClassError", f"an object's class cannot change ({current.cls} → {body.cls}); "
                                                     "delete it and add a new one")
        changes = dict(pose=body.pose.model_dump(exclude_none=True) if body.pose else None,
                       size=body.size.model_dump() if body.size else None, state=body.state,
                       mass_kg=body.mass, material=body.material, label=body.label, room=body.room)
        if not _changes_anything(current, changes):
            return json_response(current.as_dict())
        return json_response(world.update(home, oid, **changes, source="rest").as_dict())

    route("PATCH", "/objects/{oid}", patch_object, deps=write, response_model=M.ObjectOut, tags=["objects"],
          responses=writes, response_description="the object as it is after the change")

    def delete_object(home: str = HomeP, oid: str = IdP) -> Response:
        """Delete an object; relations that pointed at it are recomputed."""
        world.remove(home, oid, source="rest")
        return Response(status_code=204)

    route("DELETE", "/objects/{oid}", delete_object, deps=write, status_code=204, tags=["objects"],
          response_description="deleted; no body", responses=error_responses(401, 403, 404, 405, 421, 422, 429, 503))

    # --- planning questions ----------------------------------------------------------------------
    def heaters(home: str = HomeP, oid: str = IdP) -> Response:
        """Appliances that can heat the object."""
        return json_response({"home": home, "object": oid, "appliances": _objs(world.heaters_for(home, oid))})

    route("GET", "/objects/{oid}/heaters", heaters, deps=read, response_model=M.AgentsOut, tags=["planning"],
          responses=reads, response_description="the appliances that can heat the object")

    def coolers(home: str = HomeP, oid: str = IdP) -> Response:
        """Appliances that can cool the object."""
        return json_response({"home": home, "object": oid, "appliances": _objs(world.coolers_for(home, oid))})

    route("GET", "/objects/{oid}/coolers", coolers, deps=read, response_model=M.AgentsOut, tags=["planning"],
          responses=reads, response_description="the appliances that can cool the object")

    def contents(home: str = HomeP, oid: str = IdP) -> Response:
        """Objects inside a receptacle."""
        return json_response({"home": home, "object": oid, "contents": _objs(world.contents(home, oid))})

    route("GET", "/objects/{oid}/contents", contents, deps=read, response_model=M.ContentsOut, tags=["planning"],
          responses=reads, response_description="the objects inside the receptacle")

    def can_heat(home: str = HomeP, oid: str = IdP,
                 appliance: str = Path(..., pattern=ID_PATTERN, description="id of the appliance to ask about"),
                 mode: str = Query("heat", pattern="^(heat|cool)$",
                                   description="heat: can it heat the object; cool: can it cool it")) -> Response:
        """Whether the appliance can heat (or cool, `mode=cool`) the object, and the rule that decides it."""
        ok, reason = world.why_not_heat(home, oid, appliance, mode)
        return json_response({"home": home, "object": oid, "appliance": appliance, "mode": mode,
                              "possible": bool(ok), "reason": reason})

    route("GET", "/objects/{oid}/check/{appliance}", can_heat, deps=read, response_model=M.CheckOut,
          tags=["planning"], responses=reads, response_description="the verdict and the deciding rule")

    def heatable(home: str = HomeP) -> Response:
        """Every object some appliance can heat, with those appliances."""
        items = [{"object": o.as_dict(), "appliances": _objs(a)} for o, a in world.heatable(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/heatable", heatable, deps=read, response_model=M.ThermalOut, tags=["planning"], responses=reads,
          response_description="each heatable object with the appliances that can heat it")

    def coolable(home: str = HomeP) -> Response:
        """Every object some appliance can cool, with those appliances."""
        items = [{"object": o.as_dict(), "appliances": _objs(a)} for o, a in world.coolable(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/coolable", coolable, deps=read, response_model=M.ThermalOut, tags=["planning"], responses=reads,
          response_description="each coolable object with the appliances that can cool it")

    def closed_receptacles(home: str = HomeP) -> Response:
        """Openable receptacles that are closed, with what is inside each."""
        items = [{"object": o.as_dict(), "contents": _objs(c)} for o, c in world.closed_receptacles(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/closed-receptacles", closed_receptacles, deps=read, response_model=M.ClosedReceptaclesOut,
          tags=["planning"], responses=reads, response_description="each closed receptacle with its contents")

    return router


__all__ = ["home_check", "home_out", "json_response", "objects_router"]
