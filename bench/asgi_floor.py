"""The Python HTTP floor for bench/api.py: a bare ASGI app on the same uvicorn (h11) as `semantic-twin serve`.

    python -m uvicorn asgi_floor:app      # with FLOOR_STORE=DIR (an embedded store) and FLOOR_MODE=fixed|query

`query` evaluates each GET's `query` (and `default-graph-uri`) with pyoxigraph in the server process, on the
store opened read-only, and answers SPARQL JSON: no auth, no guard, no time limit, no worker process.
`fixed` answers a query's first result again without evaluating it. Neither is a server anyone should run;
they measure what any Python route on this stack can reach, side by side with `/sparql`.
"""

from __future__ import annotations

import os
from typing import Any
from urllib.parse import parse_qs

import pyoxigraph as ox

_store = ox.Store.read_only(os.environ["FLOOR_STORE"])
_fixed = os.environ.get("FLOOR_MODE", "query") == "fixed"
_cached: dict[bytes, bytes] = {}


def _answer(query_string: bytes) -> bytes:
    params = parse_qs(query_string.decode())
    graphs = [ox.NamedNode(g) for g in params.get("default-graph-uri", [])]
    result: Any = _store.query(params["query"][0], default_graph=graphs or None)
    return result.serialize(format=ox.QueryResultsFormat.JSON)


async def app(scope: dict[str, Any], receive: Any, send: Any) -> None:
    if scope["type"] != "http":
        return
    key = scope["query_string"]
    body = _cached.get(key) if _fixed else None
    if body is None:
        body = _cached[key] = _answer(key)
    await send({"type": "http.response.start", "status": 200,
                "headers": [(b"content-type", b"application/sparql-results+json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
