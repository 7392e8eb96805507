"""`TwinClient`: the World's query and write methods over the REST API and the SPARQL endpoint.

A planning script switches between in-process and HTTP by one line::

    world = World.open(Path("data"))                # in-process
    world = TwinClient("http://127.0.0.1:8000")      # over HTTP

The methods take the same arguments (the home first) and return the same types (`TwinObject`,
lists of `(TwinObject, [TwinObject])`, pyoxigraph query results), and 4xx answers raise the same
typed errors (`UnknownObjectError`, `InvalidStateError`, …). `home` may be left out (None), in which
case the client's default home is used.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any
from urllib.parse import quote

import httpx

from . import errors as E
from .codec import Room
from .events import Event
from .objects import Pose, Size, TwinObject
from .robot_state import RobotState
from .store import RESULT_TYPES, QueryResult, decode_results


class ApiError(E.TwinError):
    """An answer of the API that no knowledge-base error describes (bad request shape, 406, 413, …)."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


class AuthError(ApiError):
    """The server refused the request for want of (the right) bearer token."""


def _error_classes() -> dict[str, type[E.TwinError]]:
    out: dict[str, type[E.TwinError]] = {
        name: cls for name, cls in vars(E).items() if isinstance(cls, type) and issubclass(cls, E.TwinError)
    }
    out.update(Unauthorized=AuthError, Forbidden=AuthError,
               UnknownFilter=E.InvalidStateError)  # World.objects(state={"nope": …}) raises InvalidStateError
    return out


_ERRORS = _error_classes()
_BY_STATUS = {404: E.UnknownObjectError, 409: E.DuplicateObjectError, 503: E.StoreError}


def _pose(p: Pose | Mapping[str, float] | None) -> dict[str, float] | None:
    if p is None:
        return None
    if isinstance(p, Pose):
        return {"x": p.x, "y": p.y, "z": p.z, "yaw": p.yaw}
    return dict(p)


def _size(s: Size | Mapping[str, float] | None) -> dict[str, float] | None:
    if s is None:
        return None
    if isinstance(s, Size):
        return {"x": s.x, "y": s.y, "z": s.z}
    return dict(s)


def _param(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


class TwinClient:
    """The twin over HTTP (see the module doc)."""

    def __init__(self, url: str, token: str | None = None, home: str = "paper_lab", *, timeout_s: float = 30.0,
                 transport: httpx.BaseTransport | None = None) -> None:
        self.url = url.rstrip("/")
        self.home = home
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout_s, transport=transport)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> TwinClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- plumbing --------------------------------------------------------------------------------
    def _h(self, home: str | None) -> str:
        return quote(home or self.home, safe="")

    def _request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            resp = self._http.request(method, path, **kwargs)
        except httpx.TimeoutException as exc:
            raise E.QueryTimeoutError(f"{self.url}{path}: no answer in time") from exc
        except httpx.HTTPError as exc:
            raise E.StoreError(f"{self.url}{path}: {exc}") from exc
        if resp.status_code >= 400:
            raise self._error(resp)
        return resp

    @staticmethod
    def _error(resp: httpx.Response) -> E.TwinError:
        try:
            body = resp.json()
            name, detail = str(body.get("error", "")), body.get("detail", resp.text)
        except (ValueError, AttributeError):
            name, detail = "", resp.text
        cls = _ERRORS.get(name)
        message = str(detail) if not isinstance(detail, str) else detail
        if cls is not None and not issubclass(cls, ApiError):
            return cls(message)
        if cls is not None:
            return cls(message, resp.status_code)
        fallback = _BY_STATUS.get(resp.status_code)
        if fallback is not None and name == "":
            return fallback(message)
        return ApiError(f"HTTP {resp.status_code} {name}: {message}", resp.status_code)

    def _get(self, path: str, **params: Any) -> Any:
        return self._request("GET", path, params={k: _param(v) for k, v in params.items() if v is not None}).json()

    @staticmethod
    def _obj(d: dict[str, Any]) -> TwinObject:
        return TwinObject.from_dict(d)

    # --- homes -----------------------------------------------------------------------------------
    def homes(self) -> list[str]:
        return list(self._get("/homes")["homes"])

    def rooms(self, home: str | None = None) -> list[Room]:
        rooms = self._get(f"/homes/{self._h(home)}")["rooms"]
        return [Room(r["id"], r["class"], r.get("label"), tuple(r["bounds"]) if r.get("bounds") else None)
                for r in rooms]

    def home_label(self, home: str | None = None) -> str | None:
        return self._get(f"/homes/{self._h(home)}")["label"]

    def health(self) -> dict[str, Any]:
        return self._get("/health")

    # --- reads -----------------------------------------------------------------------------------
    def get(self, home: str | None, oid: str) -> TwinObject:
        return self._obj(self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}"))

    def objects(self, home: str | None = None, *, affordance: str | None = None, cls: str | None = None,
                room: str | None = None, state: Mapping[str, Any] | None = None, inside: str | None = None,
                on_top_of: str | None = None, near: str | None = None,
                limit: int | None = None, offset: int = 0) -> list[TwinObject]:
        params: dict[str, Any] = {"affordance": affordance, "class": cls, "room": room, "inside": inside,
                                  "onTopOf": on_top_of, "near": near, "limit": limit,
                                  "offset": offset or None}
        for k, v in (state or {}).items():
            if k in params:
                raise E.InvalidStateError(f"unknown state {k!r}")
            params[k] = v
        return [self._obj(d) for d in self._get(f"/homes/{self._h(home)}/objects", **params)["objects"]]

    def closed_openables(self, home: str | None = None) -> list[TwinObject]:
        return self.objects(home, affordance="Openable", state={"isOpen": False})

    # --- planning questions ----------------------------------------------------------------------
    def heaters_for(self, home: str | None, oid: str) -> list[TwinObject]:
        d = self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}/heaters")
        return [self._obj(a) for a in d["appliances"]]

    def coolers_for(self, home: str | None, oid: str) -> list[TwinObject]:
        d = self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}/coolers")
        return [self._obj(a) for a in d["appliances"]]

    def heatable(self, home: str | None = None) -> list[tuple[TwinObject, list[TwinObject]]]:
        d = self._get(f"/homes/{self._h(home)}/heatable")
        return [(self._obj(i["object"]), [self._obj(a) for a in i["appliances"]]) for i in d["items"]]

    def coolable(self, home: str | None = None) -> list[tuple[TwinObject, list[TwinObject]]]:
        d = self._get(f"/homes/{self._h(home)}/coolable")
        return [(self._obj(i["object"]), [self._obj(a) for a in i["appliances"]]) for i in d["items"]]

    def contents(self, home: str | None, oid: str) -> list[TwinObject]:
        d = self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}/contents")
        return [self._obj(o) for o in d["contents"]]

    def closed_receptacles(self, home: str | None = None) -> list[tuple[TwinObject, list[TwinObject]]]:
        d = self._get(f"/homes/{self._h(home)}/closed-receptacles")
        return [(self._obj(i["object"]), [self._obj(c) for c in i["contents"]]) for i in d["items"]]

    def why_not_heat(self, home: str | None, oid: str, appliance: str, mode: str = "heat") -> tuple[bool, str]:
        d = self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}/check/{quote(appliance, safe='')}",
                      mode=mode)
        return bool(d["possible"]), str(d["reason"])

    # --- writes ----------------------------------------------------------------------------------
    def add(self, home: str | None = None, *, id: str, cls: str, pose: Pose | Mapping[str, float],
            size: Size | Mapping[str, float], state: Mapping[str, Any] | None = None, mass_kg: float | None = None,
            material: str | None = None, room: str | None = None, label: str | None = None) -> TwinObject:
        body = {"id": id, "class": cls, "pose": _pose(pose), "size": _size(size), "state": dict(state or {}),
                "mass": mass_kg, "material": material, "room": room, "label": label}
        return self._obj(self._request("POST", f"/homes/{self._h(home)}/objects",
                                       json={k: v for k, v in body.items() if v is not None}).json())

    def update(self, home: str | None, oid: str, *, pose: Pose | Mapping[str, float] | None = None,
               size: Size | Mapping[str, float] | None = None, state: Mapping[str, Any] | None = None,
               mass_kg: float | None = None, material: str | None = None, label: str | None = None,
               room: str | None = None) -> TwinObject:
        body = {"pose": _pose(pose), "size": _size(size), "state": dict(state) if state is not None else None,
                "mass": mass_kg, "material": material, "label": label, "room": room}
        return self._obj(self._request("PATCH", f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}",
                                       json={k: v for k, v in body.items() if v is not None}).json())

    def move(self, home: str | None, oid: str, pose: Pose | Mapping[str, float]) -> TwinObject:
        return self.update(home, oid, pose=pose)

    def remove(self, home: str | None, oid: str) -> None:
        self._request("DELETE", f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}")

    # --- SPARQL ----------------------------------------------------------------------------------
    def query(self, sparql: str, *, home: str | None = None, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None) -> QueryResult:
        """SPARQL over `/sparql`; SELECT → QuerySolutions, ASK → QueryBoolean, CONSTRUCT → list of Triples."""
        params: list[tuple[str, str]] = [("default-graph-uri", g) for g in default_graph or []]
        params += [("named-graph-uri", g) for g in named_graphs or []]
        if home is not None:
            params.append(("home", home))
        resp = self._request("POST", "/sparql", params=params, content=sparql.encode(),
                             headers={"Content-Type": "application/sparql-query", "Accept": RESULT_TYPES})
        ctype = resp.headers.get("content-type", "")
        try:
            result = decode_results(resp.content, ctype)
        except SyntaxError as exc:
            raise E.StoreError(f"unreadable answer from {self.url}/sparql: {exc}") from exc
        if result is None:
            raise E.StoreError(f"unexpected answer type {ctype!r} from {self.url}/sparql")
        return result

    def sparql_update(self, sparql: str, *, home: str | None = None) -> list[str]:
        """A SPARQL update confined to one home graph; returns the ids of the changed objects."""
        resp = self._request("POST", "/sparql/update", params={"home": home or self.home},
                             content=sparql.encode(), headers={"Content-Type": "application/sparql-update"})
        return list(resp.json()["changed"])

    # --- task feasibility (api/tasks.py; answers are the JSON of semantic_twin.tasks results) ----------
    def _task_body(self, action: str, object: str, home: str | None, roles: Mapping[str, str | None],
                   allow_base_motion: bool) -> dict[str, Any]:
        body: dict[str, Any] = {"action": action, "object": object, "home": home or self.home,
                                "allow_base_motion": allow_base_motion}
        body.update({k: v for k, v in roles.items() if v is not None})
        return body

    def feasibility(self, action: str, object: str, *, home: str | None = None, appliance: str | None = None,
                    receptacle: str | None = None, tool: str | None = None, source: str | None = None,
                    allow_base_motion: bool = True) -> dict[str, Any]:
        """POST /tasks/feasibility: {feasible, reason, plan: [{action, ...}], checks: [{name, passed, reason}], ...}."""
        roles = dict(appliance=appliance, receptacle=receptacle, tool=tool, source=source)
        return self._request("POST", "/tasks/feasibility",
                             json=self._task_body(action, object, home, roles, allow_base_motion)).json()

    def simulate(self, action: str, object: str, *, home: str | None = None, appliance: str | None = None,
                 receptacle: str | None = None, tool: str | None = None, source: str | None = None,
                 allow_base_motion: bool = True, commit: bool = False) -> dict[str, Any]:
        """POST /tasks/simulate: the feasibility answer plus `changes` and `objects` after the plan (commit: write them)."""
        roles = dict(appliance=appliance, receptacle=receptacle, tool=tool, source=source)
        body = self._task_body(action, object, home, roles, allow_base_motion)
        body["commit"] = commit
        return self._request("POST", "/tasks/simulate", json=body).json()

    # --- the live twin: robot state, events, history ---------------------------------------------------
    def set_robot_state(self, home: str | None, robot: str, message: Mapping[str, Any]) -> RobotState:
        """PUT …/robots/{robot}/state with `{"time", "joints", "base"}` (any subset); the state after it."""
        path = f"/homes/{self._h(home)}/robots/{quote(robot, safe='')}/state"
        return RobotState.from_dict(self._request("PUT", path, json=dict(message)).json())

    def robot_state(self, home: str | None, robot: str, *, at: float | str | None = None) -> RobotState:
        """The robot's state now, or `at` a past time (epoch s or RFC 3339)."""
        return RobotState.from_dict(self._get(f"/homes/{self._h(home)}/robots/{quote(robot, safe='')}/state", at=at))

    def state_stream(self, home: str | None, robot: str) -> StateStream:
        """A WebSocket for telemetry: `send(message or batch)` many times, `refusals()` for the ones the twin refused."""
        url = self.url.replace("http", "ws", 1) + f"/homes/{self._h(home)}/robots/{quote(robot, safe='')}/state/ws"
        return StateStream(url, self._http.headers.get("authorization"))

    def events(self, home: str | None = None, *, after: int = 0, limit: int | None = None,
               follow: bool = False) -> Any:
        """Committed events after seq `after`: a list (one page of `limit`), or with `follow` an endless
        iterator over the live stream that reconnects and resumes after the last event it yielded."""
        if follow:
            return self._follow(home, after)
        d = self._get(f"/homes/{self._h(home)}/events", after=after, limit=limit or 100)
        return [Event.from_dict(e) for e in d["events"]]

    def _follow(self, home: str | None, after: int) -> Iterator[Event]:
        last = after
        while True:
            try:
                with self._http.stream("GET", f"/homes/{self._h(home)}/events", params={"after": last},
                                       headers={"Accept": "text/event-stream", "Last-Event-ID": str(last)},
                                       timeout=httpx.Timeout(10.0, read=60.0)) as resp:
                    if resp.status_code >= 400:
                        resp.read()
                        raise self._error(resp)
                    data: list[str] = []
                    for line in resp.iter_lines():
                        if line.startswith("data:"):
                            data.append(line[5:].lstrip())
                        elif line == "" and data:
                            event = Event.from_dict(json.loads("\n".join(data)))
                            data = []
                            last = event.seq
                            yield event
            except (httpx.TransportError, httpx.RemoteProtocolError):
                time.sleep(RECONNECT_S)  # the server went away: reconnect and resume after `last`

    def history(self, home: str | None, oid: str, t0: float | str | None = None,
                t1: float | str | None = None) -> list[tuple[float, int, TwinObject | None]]:
        """(time, seq, object or None) of each recorded version of an object within [t0, t1]."""
        d = self._get(f"/homes/{self._h(home)}/objects/{quote(oid, safe='')}/history", **{"from": t0, "to": t1})
        return [(v["time"], v["seq"], self._obj(v["object"]) if v["object"] else None) for v in d["versions"]]

    def at(self, home: str | None, t: float | str) -> ClientAt:
        """A read-only view of the home as it was at time t (epoch s or RFC 3339)."""
        return ClientAt(self, home, t)


RECONNECT_S = 0.5


class ClientAt:
    """`TwinClient.at`: object reads with `at=` (the planning answers derive from the objects of that time)."""

    def __init__(self, client: TwinClient, home: str | None, t: float | str) -> None:
        self.client, self.home, self.t = client, home, t

    def get(self, home: str | None, oid: str) -> TwinObject:
        c = self.client
        return c._obj(c._get(f"/homes/{c._h(home or self.home)}/objects/{quote(oid, safe='')}", at=self.t))

    def objects(self, home: str | None = None, **filters: Any) -> list[TwinObject]:
        c = self.client
        params: dict[str, Any] = {"at": self.t}
        names = {"cls": "class", "on_top_of": "onTopOf"}
        for k, v in filters.items():
            if k == "state":
                params.update(v or {})
            elif v is not None:
                params[names.get(k, k)] = v
        return [c._obj(d) for d in c._get(f"/homes/{c._h(home or self.home)}/objects", **params)["objects"]]

    def heaters_for(self, home: str | None, oid: str) -> list[TwinObject]:
        return [self.get(home, a) for a in self.get(home, oid).heated_by]

    def contents(self, home: str | None, oid: str) -> list[TwinObject]:
        self.get(home, oid)
        return self.objects(home, inside=oid)

    def robot_state(self, home: str | None, robot: str) -> RobotState:
        return self.client.robot_state(home or self.home, robot, at=self.t)


class StateStream:
    """A telemetry WebSocket to one robot's state (see `TwinClient.state_stream`)."""

    def __init__(self, url: str, authorization: str | None) -> None:
        from websockets.sync.client import connect

        headers = {"Authorization": authorization} if authorization else None
        self._connection = connect(url, additional_headers=headers, open_timeout=10, proxy=None, compression=None)
        try:
            self._ws = self._connection.__enter__()
        except OSError as exc:
            raise E.StoreError(f"{url}: {exc}") from exc
        self._unanswered = 0
        self._refused: list[dict[str, str]] = []

    def send(self, message: Mapping[str, Any] | Sequence[Mapping[str, Any]]) -> None:
        """Send one state message `{"time", "joints", "base"}` (any subset), or a list of them (one batch)."""
        body = dict(message) if isinstance(message, Mapping) else [dict(m) for m in message]
        self._ws.send(json.dumps(body, allow_nan=True))
        self._unanswered += 1
        self._read_answers(0.0)  # take in the answers already there: the twin answers every frame

    def _read_answers(self, timeout: float, wait_one: bool = False) -> None:
        """Take in answers until every frame sent has one (`wait_one`: and at least one, e.g. a refused handshake)."""
        from websockets.exceptions import ConnectionClosed

        try:
            while self._unanswered or wait_one:
                answer = json.loads(self._ws.recv(timeout=timeout))
                self._unanswered, wait_one = max(0, self._unanswered - 1), False
                if "error" in answer:
                    self._refused.append({"error": answer["error"], "detail": answer["detail"]})
        except (TimeoutError, ConnectionClosed):
            return

    def refusals(self, timeout: float = 0.0) -> list[dict[str, str]]:
        """The `{"error", "detail"}` answers received so far, waiting up to `timeout` for every frame's answer
        (or, before any frame was sent, for a refusal of the connection itself)."""
        self._read_answers(timeout, wait_one=not self._unanswered)
        out, self._refused = self._refused, []
        return out

    def close(self) -> None:
        self._connection.__exit__(None, None, None)

    def __enter__(self) -> StateStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
