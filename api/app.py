"""The REST API: a thin FastAPI layer over `semantic_twin.world.World`.

Home addressing: every endpoint lives under `/homes/{home}/…`; the same endpoints without the
`/homes/{home}` prefix (`/objects`, `/heatable`, …) address the default home (the paper lab).
Handlers are plain `def`s, so FastAPI runs them in its thread pool and a slow call never blocks
the event loop; the store releases the GIL while it evaluates.
"""

from __future__ import annotations

import hmac
import inspect
import json
import math
from collections.abc import Callable
from typing import Any

from fastapi import Depends, FastAPI, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from semantic_twin.errors import TwinError
from semantic_twin.objects import TwinObject
from semantic_twin.ontology import STATE_NAMES
from semantic_twin.world import World

from . import models as M
from .errors import error_body, status_of

MAX_BODY_BYTES = 1 << 20  # 1 MiB
_ID_PATTERN = r"^[A-Za-z][A-Za-z0-9_\-]{0,127}$"


# --- plumbing --------------------------------------------------------------------------------------
class BodyLimit:
    """Refuse request bodies over `limit` bytes with 413, whether announced by Content-Length or streamed."""

    def __init__(self, app: ASGIApp, limit: int = MAX_BODY_BYTES) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = False
                if too_big:
                    await self._refuse(send)
                    return
        # Read the whole body (at most `limit` bytes) before the app sees it, then replay it.
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                await self.app(scope, _replay([message]), send)
                return
            body = message.get("body", b"")
            size += len(body)
            if size > self.limit:
                await self._refuse(send)
                return
            chunks.append(body)
            more = message.get("more_body", False)
        await self.app(scope, _replay([{"type": "http.request", "body": b"".join(chunks), "more_body": False}],
                                      receive), send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps(error_body("PayloadTooLarge", f"request body over {self.limit} bytes")).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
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


def json_response(data: Any, status: int = 200) -> Response:
    """JSON without FastAPI's generic encoder (the world's dicts are already JSON-ready)."""
    return Response(json.dumps(data, separators=(",", ":"), allow_nan=False), status_code=status,
                    media_type="application/json")


def _objs(objects: list[TwinObject]) -> list[dict[str, Any]]:
    return [o.as_dict() for o in objects]


class Auth:
    """Bearer-token checks: writes always need the token; reads only with `auth_reads`."""

    def __init__(self, token: str | None, auth_reads: bool) -> None:
        self.token, self.auth_reads = token, auth_reads

    def _check(self, request: Request) -> None:
        if self.token is None:
            raise _HTTPError(403, "Forbidden", "this server has no token configured, so it refuses writes; "
                                               "start it with --token or $SEMANTIC_TWIN_TOKEN")
        header = request.headers.get("authorization", "")
        scheme, _, value = header.partition(" ")
        if scheme.lower() != "bearer" or not value:
            raise _HTTPError(401, "Unauthorized", "send 'Authorization: Bearer <token>'")
        if not hmac.compare_digest(value.strip().encode(), self.token.encode()):
            raise _HTTPError(401, "Unauthorized", "wrong bearer token")

    # async: a plain check needs no thread-pool hop (sync dependencies each take one)
    async def write(self, request: Request) -> None:
        self._check(request)

    async def read(self, request: Request) -> None:
        if self.auth_reads:
            self._check(request)


class _HTTPError(Exception):
    def __init__(self, status: int, error: str, detail: str) -> None:
        super().__init__(detail)
        self.status, self.error, self.detail = status, error, detail


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(TwinError)
    async def twin_error(_: Request, exc: TwinError) -> JSONResponse:
        headers = {"Retry-After": "1"} if status_of(exc) == 503 else None
        return JSONResponse(error_body(type(exc).__name__, str(exc)), status_code=status_of(exc), headers=headers)

    @app.exception_handler(_HTTPError)
    async def http_error(_: Request, exc: _HTTPError) -> JSONResponse:
        headers = {"WWW-Authenticate": 'Bearer realm="semantic-twin"'} if exc.status == 401 else None
        return JSONResponse(error_body(exc.error, exc.detail), status_code=exc.status, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for e in exc.errors():
            e = {k: v for k, v in e.items() if k in ("type", "loc", "msg")}
            errors.append(json.loads(json.dumps(e, default=str)))
        msg = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg')}" for e in errors)
        return JSONResponse({"error": "RequestValidationError", "detail": msg or "invalid request",
                             "errors": errors}, status_code=422)


# --- object filters --------------------------------------------------------------------------------
# Parsed by hand rather than as 20 FastAPI Query parameters: FastAPI's per-parameter resolution was
# two thirds of the request's CPU time. They are documented in the OpenAPI schema all the same.
_STR_FILTERS = {"affordance": "class name, subclasses included (e.g. Heatable)",
                "class": "class name, subclasses included", "room": "room id", "inside": "object id",
                "onTopOf": "object id", "near": "object id"}
_BOOL_STATES = ("isOpen", "isToggledOn", "isFilled", "isSliced", "isDirty", "isCooked", "isPickedUp")
_ENUM_STATES = ("temperature", "fillLiquid")
FILTER_DOC: list[dict[str, Any]] = (
    [{"name": k, "in": "query", "required": False, "description": d, "schema": {"type": "string", "maxLength": 128}}
     for k, d in _STR_FILTERS.items()]
    + [{"name": k, "in": "query", "required": False, "schema": {"type": "boolean"}} for k in _BOOL_STATES]
    + [{"name": k, "in": "query", "required": False, "schema": {"type": "string", "maxLength": 128}}
       for k in _ENUM_STATES]
    + [{"name": "openness", "in": "query", "required": False, "schema": {"type": "number", "minimum": 0, "maximum": 1}},
       {"name": "limit", "in": "query", "required": False,
        "schema": {"type": "integer", "minimum": 0, "maximum": 1000000}},
       {"name": "offset", "in": "query", "required": False,
        "schema": {"type": "integer", "minimum": 0, "maximum": 1000000, "default": 0}}]
)
_KNOWN = set(_STR_FILTERS) | set(STATE_NAMES) | {"limit", "offset"}


def _bad_filter(detail: str) -> _HTTPError:
    return _HTTPError(422, "InvalidFilter", detail)


def parse_filters(request: Request) -> dict[str, Any]:
    """The /objects filters from the query string, validated (unknown or repeated names → 422)."""
    out: dict[str, Any] = {"state": {}}
    seen: set[str] = set()
    for name, value in request.query_params.multi_items():
        if name not in _KNOWN:
            raise _HTTPError(422, "UnknownFilter", f"unknown filter {name!r}; known: {', '.join(sorted(_KNOWN))}")
        if name in seen:
            raise _bad_filter(f"filter {name!r} given twice")
        seen.add(name)
        if len(value) > 128:
            raise _bad_filter(f"filter {name!r} is longer than 128 characters")
        if name in _STR_FILTERS:
            out[name] = value
        elif name in _BOOL_STATES:
            v = value.lower()
            if v not in ("true", "false", "1", "0"):
                raise _bad_filter(f"state filter {name!r} takes true or false, not {value!r}")
            out["state"][name] = v in ("true", "1")
        elif name in _ENUM_STATES:
            out["state"][name] = value
        elif name == "openness":
            try:
                v = float(value)
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise _bad_filter(f"openness takes a number in [0, 1], not {value!r}")
            out["state"][name] = v
        else:  # limit, offset
            try:
                n = int(value)
            except ValueError:
                n = -1
            if not 0 <= n <= 1_000_000:
                raise _bad_filter(f"{name} takes an integer in [0, 1000000], not {value!r}")
            out[name] = n
    return out


# --- the factory -----------------------------------------------------------------------------------
def create_app(world: World, *, token: str | None, auth_reads: bool = False, query_timeout_s: float = 10.0,
               default_home: str = "paper_lab", max_abandoned_queries: int = 2) -> FastAPI:
    """The REST API and the SPARQL endpoint over `world`."""
    if auth_reads and token is None:
        raise ValueError("auth_reads needs a token")
    if not (query_timeout_s > 0 and math.isfinite(query_timeout_s)):
        raise ValueError("query_timeout_s must be a positive number of seconds")
    app = FastAPI(
        title="semantic-twin",
        version="0.1.0",
        description=(
            "REST and SPARQL 1.1 access to the semantic digital twin. Every endpoint under "
            "`/homes/{home}` has a shortcut without that prefix for the default home "
            f"(`{default_home}`). Writes need `Authorization: Bearer <token>`."
        ),
    )
    app.state.world = world
    app.state.default_home = default_home
    auth = Auth(token, auth_reads)
    read, write = Depends(auth.read), Depends(auth.write)
    _install_error_handlers(app)

    def route(method: str, path: str, fn: Callable[..., Any], *, deps: Any, **kw: Any) -> None:
        """Register `fn` at `/homes/{home}{path}` and, for the default home, at `{path}`."""
        name = fn.__name__
        app.add_api_route("/homes/{home}" + path, fn, methods=[method], dependencies=[deps],
                          operation_id=f"{name}_in_home", **kw)
        sig = inspect.signature(fn)

        def shortcut(**kwargs: Any) -> Any:
            return fn(home=default_home, **kwargs)

        shortcut.__signature__ = sig.replace(parameters=[p for p in sig.parameters.values() if p.name != "home"])  # type: ignore[attr-defined]
        shortcut.__name__ = name
        shortcut.__doc__ = (fn.__doc__ or "") + f"\n\nShortcut for the default home ({default_home})."
        app.add_api_route(path or "/", shortcut, methods=[method], dependencies=[deps], operation_id=name,
                          **kw)

    HomeP = Path(..., pattern=_ID_PATTERN, description="home id")
    IdP = Path(..., pattern=_ID_PATTERN, description="object id")
    E4 = {code: {"model": M.ErrorOut} for code in (400, 401, 403, 404, 409, 413, 422, 503)}

    # --- service ---------------------------------------------------------------------------------
    @app.get("/health", response_model=M.HealthOut, tags=["service"])
    def health() -> Response:
        """Liveness and store reachability (never needs a token)."""
        try:
            n = len(world.homes())
        except TwinError as exc:
            return json_response({"status": "degraded", "store": str(exc), "homes": 0}, 503)
        return json_response({"status": "ok", "store": type(world.store).__name__, "homes": n})

    @app.get("/homes", response_model=M.HomesOut, dependencies=[read], tags=["homes"], responses=E4)
    def list_homes() -> Response:
        """Ids of every home in the store."""
        return json_response({"default": default_home, "homes": world.homes()})

    @app.get("/homes/{home}", response_model=M.HomeOut, dependencies=[read], tags=["homes"], responses=E4)
    def get_home(home: str = HomeP) -> Response:
        """A home: label, rooms and object count."""
        rooms = [{"id": r.id, "class": r.cls, "label": r.label, "bounds": list(r.bounds) if r.bounds else None}
                 for r in world.rooms(home)]
        return json_response({"id": home, "label": world.home_label(home), "rooms": rooms,
                              "objects": len(world.objects(home))})

    # --- objects ---------------------------------------------------------------------------------
    def list_objects(request: Request, home: str = HomeP) -> Response:
        """Objects matching every filter, ordered by id; state filters are `name=value` (e.g. `isOpen=false`)."""
        f = parse_filters(request)
        found = world.objects(home, affordance=f.get("affordance"), cls=f.get("class"), room=f.get("room"),
                              state=f["state"], inside=f.get("inside"), on_top_of=f.get("onTopOf"),
                              near=f.get("near"))
        offset = f.get("offset", 0)
        limit = f.get("limit")
        page = found[offset: None if limit is None else offset + limit]
        return json_response({"home": home, "total": len(found), "objects": _objs(page)})

    route("GET", "/objects", list_objects, deps=read, response_model=M.ObjectsPage, tags=["objects"], responses=E4,
          openapi_extra={"parameters": FILTER_DOC})

    def get_object(home: str = HomeP, oid: str = IdP) -> Response:
        """One object (types include inferred ones; relations and thermal links are derived)."""
        return json_response(world.get(home, oid).as_dict())

    route("GET", "/objects/{oid}", get_object, deps=read, response_model=M.ObjectOut, tags=["objects"], responses=E4)

    def create_object(body: M.ObjectIn, home: str = HomeP) -> Response:
        """Add an object; derived fields in the body (types, relations, …) are ignored and recomputed."""
        o = world.add(home, id=body.id, cls=body.cls, pose=body.pose.model_dump(), size=body.size.model_dump(),
                      state=body.state, mass_kg=body.mass, material=body.material, room=body.room,
                      label=body.label)
        return json_response(o.as_dict(), 201)

    route("POST", "/objects", create_object, deps=write, response_model=M.ObjectOut, status_code=201,
          tags=["objects"], responses=E4)

    def patch_object(body: M.ObjectPatch, home: str = HomeP, oid: str = IdP) -> Response:
        """Change pose, size, states (merged), mass, material, room or label; relations are re-derived."""
        current = world.get(home, oid)
        if body.id is not None and body.id != oid:
            raise _HTTPError(422, "InvalidIdError", f"the body's id {body.id!r} is not the path's {oid!r}")
        if body.cls is not None and body.cls != current.cls:
            raise _HTTPError(422, "UnknownClassError", f"an object's class cannot change ({current.cls} → {body.cls}); "
                                                       "delete it and add a new one")
        o = world.update(home, oid, pose=body.pose.model_dump() if body.pose else None,
                         size=body.size.model_dump() if body.size else None, state=body.state,
                         mass_kg=body.mass, material=body.material, label=body.label, room=body.room)
        return json_response(o.as_dict())

    route("PATCH", "/objects/{oid}", patch_object, deps=write, response_model=M.ObjectOut, tags=["objects"],
          responses=E4)

    def delete_object(home: str = HomeP, oid: str = IdP) -> Response:
        """Delete an object; relations that pointed at it are recomputed."""
        world.remove(home, oid)
        return Response(status_code=204)

    route("DELETE", "/objects/{oid}", delete_object, deps=write, status_code=204, tags=["objects"], responses=E4)

    # --- planning questions ----------------------------------------------------------------------
    def heaters(home: str = HomeP, oid: str = IdP) -> Response:
        """Appliances that can heat the object."""
        return json_response({"home": home, "object": oid, "appliances": _objs(world.heaters_for(home, oid))})

    route("GET", "/objects/{oid}/heaters", heaters, deps=read, response_model=M.AgentsOut, tags=["planning"],
          responses=E4)

    def coolers(home: str = HomeP, oid: str = IdP) -> Response:
        """Appliances that can cool the object."""
        return json_response({"home": home, "object": oid, "appliances": _objs(world.coolers_for(home, oid))})

    route("GET", "/objects/{oid}/coolers", coolers, deps=read, response_model=M.AgentsOut, tags=["planning"],
          responses=E4)

    def contents(home: str = HomeP, oid: str = IdP) -> Response:
        """Objects inside a receptacle."""
        return json_response({"home": home, "object": oid, "contents": _objs(world.contents(home, oid))})

    route("GET", "/objects/{oid}/contents", contents, deps=read, response_model=M.ContentsOut, tags=["planning"],
          responses=E4)

    def can_heat(home: str = HomeP, oid: str = IdP,
                 appliance: str = Path(..., pattern=_ID_PATTERN),
                 mode: str = Query("heat", pattern="^(heat|cool)$")) -> Response:
        """Whether the appliance can heat (or cool, `mode=cool`) the object, and the rule that decides it."""
        ok, reason = world.why_not_heat(home, oid, appliance, mode)
        return json_response({"home": home, "object": oid, "appliance": appliance, "mode": mode,
                              "possible": bool(ok), "reason": reason})

    route("GET", "/objects/{oid}/check/{appliance}", can_heat, deps=read, response_model=M.CheckOut,
          tags=["planning"], responses=E4)

    def heatable(home: str = HomeP) -> Response:
        """Every object some appliance can heat, with those appliances."""
        items = [{"object": o.as_dict(), "appliances": _objs(a)} for o, a in world.heatable(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/heatable", heatable, deps=read, response_model=M.ThermalOut, tags=["planning"], responses=E4)

    def coolable(home: str = HomeP) -> Response:
        """Every object some appliance can cool, with those appliances."""
        items = [{"object": o.as_dict(), "appliances": _objs(a)} for o, a in world.coolable(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/coolable", coolable, deps=read, response_model=M.ThermalOut, tags=["planning"], responses=E4)

    def closed_receptacles(home: str = HomeP) -> Response:
        """Openable receptacles that are closed, with what is inside each."""
        items = [{"object": o.as_dict(), "contents": _objs(c)} for o, c in world.closed_receptacles(home)]
        return json_response({"home": home, "items": items})

    route("GET", "/closed-receptacles", closed_receptacles, deps=read, response_model=M.ClosedReceptaclesOut,
          tags=["planning"], responses=E4)

    # --- SPARQL ----------------------------------------------------------------------------------
    from .sparql import QueryRunner, install_sparql

    runner = QueryRunner(world, timeout_s=query_timeout_s, max_abandoned=max_abandoned_queries)
    app.state.query_runner = runner
    install_sparql(app, world, runner, read=read, write=write, default_home=default_home,
                   check_read=auth.read)

    # --- task feasibility and simulation (api/tasks.py, semantic_twin.tasks) ---------------------
    from .robots_commands import robot_commands_router
    from .tasks import tasks_router

    app.include_router(tasks_router(world, read=auth.read, write=auth.write, default_home=default_home))
    app.include_router(robot_commands_router(world, read=auth.read, write=auth.write, default_home=default_home))

    app.add_middleware(BodyLimit, limit=MAX_BODY_BYTES)
    return app


__all__ = ["create_app", "MAX_BODY_BYTES"]
