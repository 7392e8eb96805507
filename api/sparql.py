"""SPARQL 1.1 Protocol: queries at `/sparql` (GET, POST form, POST sparql-query), updates at `/sparql/update`.

Time limit. pyoxigraph releases the GIL while it evaluates, so a query is evaluated on a worker
thread and the event loop and the other threads keep serving. The result is serialised by
pyoxigraph straight into a writer object whose `write()` raises once the deadline has passed:
pyoxigraph calls it every few kB of output, so a query that streams rows (SELECT, CONSTRUCT,
even a huge cross join) stops within milliseconds of its deadline. A query that produces no row
before it has done all its work (an aggregate such as COUNT over a cross join, an ORDER BY) cannot
be interrupted from Python: the client gets its 503 at the deadline, the worker finishes the
evaluation in the background and its output is discarded. At most `max_abandoned` such abandoned
evaluations may run at once (each costs one core); while that many run, new queries get 503 at
once instead of piling up. On the remote backend the query is evaluated by the remote server
(the same deadline applies to the HTTP call).
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import threading
import time
from collections.abc import Awaitable, Callable
import queue
from concurrent.futures import Future
from typing import Any, Optional
from urllib.parse import parse_qsl

import pyoxigraph as ox
from fastapi import FastAPI, Query, Request
from fastapi.responses import JSONResponse, Response
from starlette.routing import Route

from semantic_twin.errors import QueryTimeoutError, TwinError
from semantic_twin.world import World

from .errors import error_body, status_of

# Offers in server preference order (the first one is the default for a missing Accept or */*).
RESULT_TYPES: list[tuple[str, ox.QueryResultsFormat]] = [
    ("application/sparql-results+json", ox.QueryResultsFormat.JSON),
    ("application/sparql-results+xml", ox.QueryResultsFormat.XML),
    ("text/csv", ox.QueryResultsFormat.CSV),
    ("text/tab-separated-values", ox.QueryResultsFormat.TSV),
    ("application/json", ox.QueryResultsFormat.JSON),
    ("application/xml", ox.QueryResultsFormat.XML),
]
GRAPH_TYPES: list[tuple[str, ox.RdfFormat]] = [
    ("text/turtle", ox.RdfFormat.TURTLE),
    ("application/n-triples", ox.RdfFormat.N_TRIPLES),
    ("application/ld+json", ox.RdfFormat.JSON_LD),
    ("text/plain", ox.RdfFormat.N_TRIPLES),
    ("application/json", ox.RdfFormat.JSON_LD),
]
MAX_RESULT_BYTES = 256 << 20


class NotAcceptable(Exception):
    pass


def parse_accept(header: str | None) -> list[tuple[str, str, float, int]]:
    """Media ranges of an Accept header as (type, subtype, q, order)."""
    out = []
    for i, part in enumerate((header or "").split(",")):
        fields = [f.strip() for f in part.split(";")]
        if not fields[0]:
            continue
        main, _, sub = fields[0].lower().partition("/")
        q = 1.0
        for p in fields[1:]:
            k, _, v = p.partition("=")
            if k.strip().lower() == "q":
                try:
                    q = float(v)
                except ValueError:
                    q = 0.0
                if not 0.0 <= q <= 1.0 or q != q:
                    q = 0.0
        out.append((main, sub or "*", q, i))
    return out


def negotiate(header: str | None, offers: list[tuple[str, Any]]) -> tuple[str, Any]:
    """The offer with the highest q of its most specific matching range (ties: server order); RFC 9110 §12.5.1."""
    ranges = parse_accept(header)
    if not ranges:
        return offers[0]
    best, best_q = None, 0.0
    for media, fmt in offers:
        main, sub = media.split("/")
        match, spec = None, -1
        for rm, rs, q, _ in ranges:
            s = 2 if (rm, rs) == (main, sub) else 1 if (rm == main and rs == "*") else 0 if (rm, rs) == ("*", "*") else -1
            if s > spec:
                match, spec = q, s
        if match is not None and match > best_q:
            best, best_q = (media, fmt), match
    if best is None:
        raise NotAcceptable(", ".join(m for m, _ in offers))
    return best


class _Deadline(Exception):
    pass


class _DeadlineWriter:
    """A binary sink for pyoxigraph's serialisers that aborts them once the deadline has passed."""

    def __init__(self, deadline: float, cancelled: threading.Event, limit: int) -> None:
        self.deadline, self.cancelled, self.limit = deadline, cancelled, limit
        self.parts: list[bytes] = []
        self.size = 0

    def write(self, b: bytes) -> int:
        if self.cancelled.is_set() or time.monotonic() > self.deadline:
            raise _Deadline("deadline")
        self.size += len(b)
        if self.size > self.limit:
            raise _Deadline("size")
        self.parts.append(bytes(b))
        return len(b)

    def flush(self) -> None:
        pass


class DaemonPool:
    """A fixed pool of daemon threads (an abandoned evaluation must not hold up interpreter exit)."""

    def __init__(self, n: int) -> None:
        self._q: queue.SimpleQueue[tuple[Future, Callable[..., Any], dict[str, Any]] | None] = queue.SimpleQueue()
        self._threads = [threading.Thread(target=self._work, name=f"sparql-{i}", daemon=True) for i in range(n)]
        for t in self._threads:
            t.start()

    def _work(self) -> None:
        while (job := self._q.get()) is not None:
            fut, fn, kwargs = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(**kwargs))
            except BaseException as exc:  # noqa: BLE001 - handed to the waiting request
                fut.set_exception(exc)

    def submit(self, fn: Callable[..., Any], **kwargs: Any) -> Future:
        fut: Future = Future()
        self._q.put((fut, fn, kwargs))
        return fut

    def shutdown(self) -> None:
        for _ in self._threads:
            self._q.put(None)


class QueryRunner:
    """Evaluates SPARQL queries on worker threads under a time limit (see the module doc)."""

    def __init__(self, world: World, *, timeout_s: float = 10.0, max_abandoned: int = 2, workers: int = 16,
                 max_result_bytes: int = MAX_RESULT_BYTES) -> None:
        self.world, self.timeout_s, self.max_abandoned = world, timeout_s, max_abandoned
        self.max_result_bytes = max_result_bytes
        self._pool = DaemonPool(workers + max_abandoned)
        self._abandoned = 0
        self._lock = threading.Lock()

    @property
    def abandoned(self) -> int:
        """Evaluations that passed their deadline and are still running."""
        return self._abandoned

    def evaluate(self, sparql: str, *, accept: str | None, home: str | None, default_graph: list[str] | None,
                 named_graphs: list[str] | None, deadline: float, cancelled: threading.Event) -> tuple[bytes, str]:
        """Run one query and serialise its result in the negotiated format (runs on a worker thread)."""
        if named_graphs and default_graph is None and home is None:
            default_graph = []  # SPARQL 1.1 Protocol §2.1.4: named-graph-uri alone → empty default graph
        if default_graph and named_graphs is None:
            named_graphs = []  # and default-graph-uri alone → no named graphs
        limit = getattr(self.world.store, "time_limit", None)  # RemoteStore: the HTTP call gets the deadline
        with limit(deadline - time.monotonic()) if limit is not None else contextlib.nullcontext():
            result = self.world.query(sparql, home=home, default_graph=default_graph, named_graphs=named_graphs)
        try:
            media, fmt = negotiate(accept, RESULT_TYPES if isinstance(result, (ox.QuerySolutions, ox.QueryBoolean))
                                   else GRAPH_TYPES)
        except NotAcceptable:
            del result
            raise
        out = _DeadlineWriter(deadline, cancelled, self.max_result_bytes)
        error = self._serialize(result, out, fmt)
        # pyoxigraph's result iterators must be dropped on the thread that made them: drop it here,
        # before an error (whose traceback could keep it alive) leaves this thread.
        del result
        if error is not None:
            raise error
        return b"".join(out.parts), media

    def _serialize(self, result: Any, out: _DeadlineWriter, fmt: Any) -> TwinError | None:
        """Serialise into `out`; return (not raise) the error, so no traceback holds on to `result`."""
        try:
            if isinstance(result, (ox.QuerySolutions, ox.QueryTriples, ox.QueryBoolean)):
                result.serialize(out, format=fmt)
            else:  # a list of triples from the remote store
                ox.serialize(result, out, format=fmt)
            return None
        except _Deadline as exc:
            reason = str(exc)
        except OSError as exc:
            reason = "deadline" if "deadline" in str(exc) else "size" if "size" in str(exc) else str(exc)
        if reason == "size":
            return QueryTimeoutError(f"the result is larger than {self.max_result_bytes} bytes; "
                                     "narrow the query or add a LIMIT")
        if reason == "deadline":
            return QueryTimeoutError(f"query exceeded the {self.timeout_s:g} s time limit and was cancelled")
        return TwinError(f"query evaluation failed: {reason}")

    async def run(self, sparql: str, *, accept: str | None, home: str | None, default_graph: list[str] | None,
                  named_graphs: list[str] | None) -> tuple[bytes, str]:
        if self._abandoned >= self.max_abandoned:
            raise QueryTimeoutError(f"the server is still finishing {self._abandoned} cancelled queries; retry later")
        deadline = time.monotonic() + self.timeout_s
        cancelled = threading.Event()
        fut = self._pool.submit(self.evaluate, sparql=sparql, accept=accept, home=home, default_graph=default_graph,
                                named_graphs=named_graphs, deadline=deadline, cancelled=cancelled)
        afut = asyncio.wrap_future(fut)
        try:
            return await asyncio.wait_for(asyncio.shield(afut), timeout=self.timeout_s + 0.05)
        except asyncio.TimeoutError:
            cancelled.set()
            afut.add_done_callback(lambda f: f.cancelled() or f.exception())  # retrieved: no "never retrieved" log
            with self._lock:
                self._abandoned += 1

            def done(_: Any) -> None:
                with self._lock:
                    self._abandoned -= 1

            fut.add_done_callback(done)
            raise QueryTimeoutError(f"query exceeded the {self.timeout_s:g} s time limit; its evaluation "
                                    "is being abandoned") from None

    def close(self) -> None:
        self._pool.shutdown()


def _error(exc: BaseException) -> JSONResponse:
    code = status_of(exc)
    headers = {"Retry-After": "1"} if code == 503 else None
    return JSONResponse(error_body(type(exc).__name__, str(exc)), status_code=code, headers=headers)


def _bad(detail: str, code: int = 400, error: str = "InvalidQueryError") -> JSONResponse:
    return JSONResponse(error_body(error, detail), status_code=code)


_FORM = "application/x-www-form-urlencoded"
_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]{0,127}$")


async def _protocol_params(request: Request, kind: str) -> tuple[str | None, list[tuple[str, str]]] | JSONResponse:
    """The operation text and the other protocol parameters of a GET or POST request."""
    params = list(request.query_params.multi_items())
    if request.method == "GET":
        ops = [v for k, v in params if k == kind]
        return (ops[0] if len(ops) == 1 else None), [(k, v) for k, v in params if k != kind]
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    body = await request.body()
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        return _bad("the request body is not UTF-8")
    if ctype == _FORM:
        form = parse_qsl(text, keep_blank_values=True)
        ops = [v for k, v in form if k == kind]
        if len(ops) != 1:
            return _bad(f"send exactly one '{kind}' parameter")
        return ops[0], params + [(k, v) for k, v in form if k != kind]
    if ctype == f"application/sparql-{kind}":
        if any(k == kind for k, _ in params):
            return _bad(f"'{kind}' given both in the URL and as the body")
        return text, params
    return _bad(f"POST a form ({_FORM}) or application/sparql-{kind}; got {ctype or 'no Content-Type'}", 415,
                "UnsupportedMediaType")


def install_sparql(app: FastAPI, world: World, runner: QueryRunner, *, read: Any, write: Any,
                   default_home: str, check_read: Callable[[Request], Awaitable[None]] | None = None) -> None:
    """Add `/sparql` and `/sparql/update` to the app."""

    query_doc = {
        "requestBody": {"content": {
            _FORM: {"schema": {"type": "object", "properties": {
                "query": {"type": "string"},
                "default-graph-uri": {"type": "array", "items": {"type": "string"}},
                "named-graph-uri": {"type": "array", "items": {"type": "string"}}}, "required": ["query"]}},
            "application/sparql-query": {"schema": {"type": "string"}},
        }},
        "responses": {"200": {"description": "results", "content": {
            m: {} for m, _ in RESULT_TYPES + GRAPH_TYPES}}},
    }

    async def run_query(request: Request) -> Response:
        parsed = await _protocol_params(request, "query")
        if isinstance(parsed, Response):
            return parsed
        sparql, params = parsed
        if not sparql:
            return _bad("missing 'query' parameter (exactly one)")
        dg = [v for k, v in params if k == "default-graph-uri"]
        ng = [v for k, v in params if k == "named-graph-uri"]
        for iri in dg + ng:
            try:
                ox.NamedNode(iri)
            except ValueError as exc:
                return _bad(f"invalid graph IRI {iri!r}: {exc}")
        homes = [v for k, v in params if k == "home"]
        if len(homes) > 1 or (homes and dg):
            return _bad("give at most one 'home', and not together with default-graph-uri")
        if homes and not _ID.match(homes[0]):
            return _bad(f"invalid home id {homes[0]!r}", 404, "UnknownHomeError")
        try:
            body, media = await runner.run(sparql, accept=request.headers.get("accept"),
                                           home=homes[0] if homes else None,
                                           default_graph=dg or None, named_graphs=ng or None)
        except NotAcceptable as exc:
            return _bad(f"cannot answer in any type the Accept header allows; offered: {exc}", 406, "NotAcceptable")
        except TwinError as exc:
            return _error(exc)
        ctype = media + ("; charset=utf-8" if not media.endswith("json") else "")
        return Response(body, media_type=ctype, headers={"Vary": "Accept"})

    async def sparql_get(request: Request,
                         query: Optional[str] = Query(None, description="SPARQL 1.1 query"),
                         default_graph_uri: Optional[list[str]] = Query(None, alias="default-graph-uri"),
                         named_graph_uri: Optional[list[str]] = Query(None, alias="named-graph-uri"),
                         home: Optional[str] = Query(None, description="default graph = this home + the ontology")
                         ) -> Response:
        """SPARQL 1.1 query by GET. SELECT/ASK: JSON (default), XML, CSV, TSV; CONSTRUCT/DESCRIBE: Turtle
        (default), N-Triples, JSON-LD, chosen by `Accept` (q-values honoured). Without `default-graph-uri` or
        `home` the default graph is the union of all graphs."""
        return await run_query(request)

    async def sparql_post(request: Request,
                          home: Optional[str] = Query(None, description="default graph = this home + the ontology")
                          ) -> Response:
        """SPARQL 1.1 query by POST (form-encoded `query=` or a raw `application/sparql-query` body)."""
        return await run_query(request)

    app.add_api_route("/sparql", sparql_get, methods=["GET"], dependencies=[read], tags=["sparql"])
    app.add_api_route("/sparql", sparql_post, methods=["POST"], dependencies=[read], tags=["sparql"],
                      openapi_extra=query_doc)

    if check_read is not None:
        # The hot path: a plain Starlette route placed before the documented FastAPI routes, so
        # that FastAPI's per-request parameter and dependency resolution (a third of the CPU time
        # of a small query) is skipped. Same handler, same auth check; the FastAPI routes above
        # stay for the OpenAPI schema.
        async def fast_query(request: Request) -> Response:
            try:
                await check_read(request)
            except Exception as exc:  # the auth check's own HTTP error
                status = getattr(exc, "status", None)
                if status is None:
                    raise
                headers = {"WWW-Authenticate": 'Bearer realm="semantic-twin"'} if status == 401 else None
                return JSONResponse(error_body(exc.error, exc.detail), status_code=status,  # type: ignore[attr-defined]
                                    headers=headers)
            return await run_query(request)

        app.router.routes.insert(0, Route("/sparql", fast_query, methods=["GET", "POST"], include_in_schema=False))

    update_doc = {
        "requestBody": {"content": {
            _FORM: {"schema": {"type": "object", "properties": {"update": {"type": "string"}},
                               "required": ["update"]}},
            "application/sparql-update": {"schema": {"type": "string"}},
        }},
    }
    update_lock = asyncio.Lock()

    async def sparql_update(request: Request,
                            home: Optional[str] = Query(None, description=f"the home graph to change "
                                                                          f"(default {default_home})")) -> Response:
        """SPARQL 1.1 Update confined to one home graph (token required); type closures, relations and
        thermal links are re-derived. `using-graph-uri` / `using-named-graph-uri` are not supported."""
        parsed = await _protocol_params(request, "update")
        if isinstance(parsed, Response):
            return parsed
        sparql, params = parsed
        if not sparql:
            return _bad("missing 'update' parameter (exactly one)")
        if any(k in ("using-graph-uri", "using-named-graph-uri") for k, _ in params):
            return _bad("using-graph-uri / using-named-graph-uri are not supported; updates address one home")
        homes = [v for k, v in params if k == "home"]
        if len(homes) > 1:
            return _bad("give at most one 'home'")
        target = homes[0] if homes else default_home
        if not _ID.match(target):
            return _bad(f"invalid home id {target!r}", 404, "UnknownHomeError")
        try:
            async with update_lock:
                changed = await asyncio.get_running_loop().run_in_executor(
                    None, lambda: world.sparql_update(sparql, home=target))
        except TwinError as exc:
            return _error(exc)
        return JSONResponse({"home": target, "changed": changed})

    app.add_api_route("/sparql/update", sparql_update, methods=["POST"], dependencies=[write], tags=["sparql"],
                      openapi_extra=update_doc)


__all__ = ["QueryRunner", "install_sparql", "negotiate"]
