"""The SPARQL endpoints: queries at `/sparql` (GET, POST form, POST sparql-query), updates at `/sparql/update`.

Every query and update text passes `semantic_twin.sparql_guard` before an engine sees it;
queries are evaluated by a `QueryRunner` (api/query_runner.py) under the time limit. A token
scoped to some homes queries only those homes (and the ontology): naming another graph is a 403.
"""

from __future__ import annotations

import asyncio
from typing import Optional

from fastapi import APIRouter, FastAPI, Query, Request
from fastapi.responses import Response
from starlette.routing import Route

from semantic_twin import codec, sparql_guard, sparql_text
from semantic_twin.errors import InvalidQueryError, QueryTimeoutError, TwinError
from semantic_twin.home_copy import answers_from_copy
from semantic_twin.objects import ID_PATTERN
from semantic_twin.sparql_guard import QueryLimits
from semantic_twin.world import World, with_prefixes

from .auth import Auth, Principal
from .models import UpdateOut
from .errors import ApiError, error_response, error_responses, exception_response
from .objects import json_response
from .query_runner import QueryJob, QueryRunner
from .service_relay import SERVICE_TIMEOUT, ServiceRelay, is_relay_timeout
from .sparql_protocol import (FORM, GRAPH_TYPES, RESULT_TYPES, NotAcceptable, Operation, ProtocolError,
                              QueryDataset, parse_operation, query_dataset, update_target)

_ONTOLOGY = [codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH]


async def _guard(text: str, limits: QueryLimits) -> None:
    """`sparql_guard.check`, off the event loop for long texts (lexing 1 MiB takes most of a second)."""
    if len(text) > 10_000:
        await asyncio.to_thread(sparql_guard.check, text, limits)
    else:
        sparql_guard.check(text, limits)


async def _operation(request: Request, kind: str) -> Operation:
    body = b"" if request.method == "GET" else await request.body()
    return parse_operation(request.method, request.headers.get("content-type", ""),
                           list(request.query_params.multi_items()), body, kind)


def _home_of(iri: str) -> str | None:
    """The home a graph or object IRI belongs to ('' for the bare namespace), None outside it."""
    if not iri.startswith(codec.HOME_NS):
        return None
    return iri[len(codec.HOME_NS):].split("/", 1)[0].split("#", 1)[0]


def confine(who: Principal, text: str, ds: QueryDataset) -> QueryDataset:
    """The dataset a scoped caller's query may see (its homes and the ontology); 403 if it names another."""
    if who.homes is None:
        return ds
    homes = who.homes
    if ds.home is not None and ds.home not in homes:
        raise ApiError(403, "Forbidden", f"token {who.name!r} may not read home {ds.home!r}")
    for iri in (ds.default_graph or []) + (ds.named_graphs or []) + sparql_text.iris(text):
        owner = _home_of(iri)
        if owner is not None and owner not in homes:
            raise ApiError(403, "Forbidden", f"token {who.name!r} may not read <{iri}>: it belongs to "
                                             f"{'another home' if owner else 'no single home'}")
    own = sorted(codec.home_iri(h) for h in homes)
    allowed = set(own) | set(_ONTOLOGY)
    # The dataset is fixed to the caller's graphs whatever the text says (FROM, GRAPH ?g), so what
    # the lexical check above cannot see (prefixed names, BASE) still finds nothing else.
    default = ds.default_graph if ds.default_graph is not None else (
        [codec.home_iri(ds.home)] if ds.home is not None else own) + _ONTOLOGY
    named = ds.named_graphs if ds.named_graphs is not None else own + _ONTOLOGY
    if not set(default) <= allowed or not set(named) <= allowed:
        raise ApiError(403, "Forbidden", f"token {who.name!r} may read only its homes and the ontology")
    return QueryDataset(None, default, named)


def base_iri(request: Request, home: str | None) -> str:
    """The base IRI of an operation: the home's IRI (as a namespace, so <cup> is its cup) or the endpoint URL."""
    return codec.home_iri(home) + "/" if home is not None else str(request.url.replace(query="", fragment=""))


def _job(world: World, text: str, ds: QueryDataset, accept: str | None, base: str) -> QueryJob:
    default, named = ds.default_graph, ds.named_graphs
    sparql = f"BASE <{base}>\n" + with_prefixes(text)
    if ds.home is not None:
        revision = world.home_revision(ds.home)  # UnknownHomeError for a home that does not exist
        default = [codec.home_iri(ds.home), *_ONTOLOGY]
        if named is None and answers_from_copy(text):  # the prologue added above names no dataset or GRAPH
            return QueryJob(sparql, default, named, accept, ds.home, revision)
    elif named is not None and default is None:
        default = []  # SPARQL 1.1 Protocol §2.1.4: named-graph-uri alone → empty default graph
    elif default is not None and named is None:
        named = []  # and default-graph-uri alone → no named graphs
    return QueryJob(sparql, default, named, accept)


def install_sparql(app: FastAPI, world: World, runner: QueryRunner, auth: Auth, *, default_home: str,
                   limits: QueryLimits, relay: ServiceRelay | None) -> None:
    """Add `/sparql` and `/sparql/update` to the app; allowed SERVICE and LOAD calls go through `relay`."""
    router = APIRouter(tags=["sparql"])

    def routed(text: str) -> str:
        return relay.route(text) if relay is not None else text

    async def run_query(request: Request) -> Response:
        try:
            who = auth.reader(request)
            op = await _operation(request, "query")
            await _guard(op.text, limits)
            protocol_ds = query_dataset(op)
            ds = confine(who, op.text, protocol_ds)
            base = base_iri(request, protocol_ds.home)
            answer = await runner.run(_job(world, routed(op.text), ds, request.headers.get("accept"), base))
        except ProtocolError as exc:
            return error_response(exc.status, exc.error, exc.detail)
        except NotAcceptable as exc:
            return error_response(406, "NotAcceptable",
                                  f"cannot answer in any type the Accept header allows; offered: {exc}")
        except (TwinError, ApiError) as exc:
            return exception_response(exc)
        ctype = answer.media + ("; charset=utf-8" if not answer.media.endswith("json") else "")
        # Server-Timing (W3C): what answered (the home's in-memory copy or the store) and how long it took.
        return Response(answer.body, media_type=ctype,
                        headers={"Vary": "Accept", "Server-Timing": f"{answer.source};dur={answer.eval_ms:.2f}"})

    query_codes = error_responses(400, 401, 403, 404, 405, 406, 408, 413, 415, 421, 429, 503)
    results = {"description": "SELECT/ASK results or a CONSTRUCT/DESCRIBE graph, in the type `Accept` picks",
               "content": {m: {"schema": {"type": "string", "description": f"the results as {m}"}}
                           for m, _ in RESULT_TYPES + GRAPH_TYPES}}
    query_text = {"type": "string", "description": "a SPARQL 1.1 query; unless it declares `:` itself, the prefixes "
                                                   "`:` (household) and `rdfs:` are declared for it, and relative "
                                                   "IRIs such as <cup> resolve in `home`"}
    graphs = {"type": "array", "items": {"type": "string"}}
    default_graphs = {**graphs, "description": "IRIs of the graphs whose union is the default graph "
                                               "(SPARQL 1.1 Protocol); not with `home`"}
    named_graphs = {**graphs, "description": "IRIs of the graphs GRAPH ?g may match (SPARQL 1.1 Protocol)"}
    home_doc = {"name": "home", "in": "query", "required": False, "schema": {"type": "string", "pattern": ID_PATTERN},
                "description": "the default graph is this home plus the ontology (default: every graph a token "
                               "may read)"}
    example_query = ("PREFIX : <https://w3id.org/semantic-twin/household#>\n"
                     "PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"
                     "SELECT ?o ?cls WHERE { ?o a ?cls . ?cls rdfs:subClassOf* :Appliance } LIMIT 10")
    # The query routes are documented with raw OpenAPI parameters: the plain Starlette route below answers
    # them, so FastAPI never parses these (and must not document a validation answer that cannot occur).
    get_doc = {"parameters": [
        {"name": "query", "in": "query", "required": True, "schema": {"type": "string"}, "example": example_query,
         "description": query_text["description"]},
        {"name": "default-graph-uri", "in": "query", "required": False, "schema": graphs,
         "description": default_graphs["description"]},
        {"name": "named-graph-uri", "in": "query", "required": False, "schema": graphs,
         "description": named_graphs["description"]},
        home_doc]}
    query_doc = {
        "parameters": [home_doc],
        "requestBody": {"required": True, "content": {
            FORM: {"schema": {"type": "object", "properties": {
                "query": query_text, "default-graph-uri": default_graphs, "named-graph-uri": named_graphs},
                "required": ["query"]}, "example": {"query": example_query}},
            "application/sparql-query": {"schema": {"type": "string"}, "example": example_query},
        }},
        "responses": {"200": results},
    }

    # These documented routes are shadowed by the plain Starlette route below (the same handler); they
    # are here for the OpenAPI schema.
    get_codes = {c: r for c, r in query_codes.items() if c != 415}  # a GET sends no body

    @router.get("/sparql", responses={**get_codes, 200: results}, response_class=Response, openapi_extra=get_doc)
    async def sparql_get(request: Request) -> Response:
        """SPARQL 1.1 query by GET. SELECT/ASK: JSON (default), XML, CSV, TSV; CONSTRUCT/DESCRIBE: Turtle
        (default), N-Triples, JSON-LD, RDF/XML, chosen by `Accept` (q-values honoured). Without `default-graph-uri` or
        `home` the default graph is the union of all graphs (a scoped token's: its homes and the ontology)."""
        return await run_query(request)

    @router.post("/sparql", responses=query_codes, response_class=Response, openapi_extra=query_doc)
    async def sparql_post(request: Request) -> Response:
        """SPARQL 1.1 query by POST (form-encoded `query=` or a raw `application/sparql-query` body)."""
        return await run_query(request)

    example_update = ("PREFIX : <https://w3id.org/semantic-twin/household#>\n"
                      "DELETE { ?cup :isFilled ?was } INSERT { ?cup :isFilled true }\n"
                      "WHERE { BIND(<https://w3id.org/semantic-twin/home/paper_lab/cup> AS ?cup) "
                      "?cup :isFilled ?was }")
    update_text = {"type": "string", "description": "a SPARQL 1.1 update that changes only the home's graph"}
    update_doc = {
        "requestBody": {"required": True, "content": {
            FORM: {"schema": {"type": "object", "properties": {
                "update": update_text,
                "home": {"type": "string", "description": "the home graph to change (instead of the query string)"}},
                "required": ["update"]}, "example": {"update": example_update, "home": "paper_lab"}},
            "application/sparql-update": {"schema": update_text, "example": example_update},
        }},
    }
    update_lock = asyncio.Lock()

    @router.post("/sparql/update", responses=error_responses(400, 401, 403, 404, 405, 408, 413, 415, 421, 422, 503),
                 openapi_extra=update_doc, response_model=UpdateOut, response_description="the objects it changed")
    async def sparql_update(request: Request,
                            home: Optional[str] = Query(None, description=f"the home graph to change "
                                                                          f"(default {default_home})")) -> Response:
        """SPARQL 1.1 Update confined to one home graph (token required); type closures, relations and
        thermal links are re-derived. `using-graph-uri` / `using-named-graph-uri` are not supported."""
        try:
            op = await _operation(request, "update")
            target = update_target(op, default_home)
            auth.require(request, "write", target)
            await _guard(op.text, limits)
            async with update_lock:
                text = (f"BASE <{base_iri(request, op.values('home')[0] if op.values('home') else None)}>\n"
                        + routed(op.text))
                changed = await asyncio.get_running_loop().run_in_executor(None, _update, world, text, target)
        except ProtocolError as exc:
            return error_response(exc.status, exc.error, exc.detail)
        except (TwinError, ApiError) as exc:
            return exception_response(exc)
        return json_response({"home": target, "changed": changed})

    app.include_router(router)
    # The hot path: a plain Starlette route placed before the documented FastAPI routes, so that
    # FastAPI's per-request parameter and dependency resolution (a third of the CPU time of a small
    # query) is skipped. Same handler, same checks.
    app.router.routes.insert(0, Route("/sparql", run_query, methods=["GET", "POST"], include_in_schema=False))


def _update(world: World, text: str, home: str) -> list[str]:
    try:
        return world.sparql_update(text, home=home)
    except InvalidQueryError as exc:
        if exc.__cause__ is not None and is_relay_timeout(exc.__cause__):  # a LOAD through the relay
            raise QueryTimeoutError(SERVICE_TIMEOUT) from None
        raise
    except (OSError, RuntimeError) as exc:
        if is_relay_timeout(exc):
            raise QueryTimeoutError(SERVICE_TIMEOUT) from None
        # pyoxigraph's evaluation errors (DROP GRAPH of a missing graph, a failing operation in a sequence)
        raise InvalidQueryError(f"SPARQL update failed: {exc}") from None


__all__ = ["confine", "install_sparql"]
