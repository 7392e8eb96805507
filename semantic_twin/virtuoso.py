"""The adapter for OpenLink Virtuoso 7's SPARQL endpoint, where it differs from the protocol as `oxigraph serve` speaks it.

Measured against Debian's virtuoso-opensource-7 (07.20.3229); each difference and what is done:

- One endpoint, `/sparql`, for queries and updates (updates need `GRANT SPARQL_UPDATE TO "SPARQL"`).
- A query POSTed directly (`application/sparql-query`) gets no answer at all: queries go as forms.
- ASK answers a one-column SELECT (`__ASK_RETVAL`, one row of 1 when true, no row when false)
  in whichever results format was asked for: it is read back as a boolean.
- CONSTRUCT and DESCRIBE are answered as SELECT results (?s ?p ?o) when the Accept header lists
  a results format first: they are asked for as N-Triples alone.
- No Graph Store Protocol without authentication: loads are INSERT DATA requests of at most
  `LOAD_CHUNK` triples (so a load is not one transaction; the world writes a home's revision last,
  so an interrupted load is seen as such). INSERT DATA refuses blank nodes: triples with one go
  together in one `INSERT { … } WHERE {}`, so each blank node stays one node.
- Blank nodes in JSON results are named `nodeID://b10001`, which is no blank node label: the
  label is reduced to its letters and digits.
- `default-graph-uri` / `named-graph-uri` do not override the query's FROM / FROM NAMED: when
  they are given, those clauses are taken out of the query first.
- With no dataset given, the default graph is already the union of every graph, including
  Virtuoso's own system graphs: Oxigraph's `union-default-graph` parameter is not sent.
"""

from __future__ import annotations

import json
import re
from urllib.parse import urlencode

import httpx
import pyoxigraph as ox

from .sparql_text import has_dataset_clause, query_form, without_dataset_clause
from .store import QueryResult, RemoteStore, decode_results

LOAD_CHUNK = 2000
_FORM = {"Content-Type": "application/x-www-form-urlencoded"}


class VirtuosoStore(RemoteStore):
    """A Virtuoso 7 server at `url` (its HTTP port), spoken to as the module doc describes."""

    def __init__(self, url: str, *, timeout_s: float = 30.0) -> None:
        super().__init__(url, query_path="/sparql", update_path="/sparql", store_path="/sparql", timeout_s=timeout_s)

    def _send_query(self, sparql: str, params: list[tuple[str, str]], union: bool) -> httpx.Response:
        if params and has_dataset_clause(sparql):
            sparql = without_dataset_clause(sparql)
        graph = query_form(sparql) in ("CONSTRUCT", "DESCRIBE")
        accept = "application/n-triples" if graph else "application/sparql-results+json"
        return self._post(self.query_url, content=urlencode([("query", sparql), *params]).encode(),
                          headers={**_FORM, "Accept": accept})

    def _decode(self, content: bytes, content_type: str, sparql: str) -> QueryResult | None:
        if query_form(sparql) == "ASK" and content_type.startswith("application/sparql-results+json"):
            rows = json.loads(content)["results"]["bindings"]
            value = bool(rows) and rows[0].get("__ASK_RETVAL", {}).get("value", "0") not in ("0", "false")
            return ox.parse_query_results(json.dumps({"head": {}, "boolean": value}).encode(),
                                          format=ox.QueryResultsFormat.JSON)
        if content_type.startswith("application/sparql-results+json") and b'"bnode"' in content:
            doc = json.loads(content)
            for row in doc["results"]["bindings"]:
                for term in row.values():
                    if term.get("type") == "bnode":  # "nodeID://b10001" is no blank node label: keep its letters
                        term["value"] = re.sub(r"[^A-Za-z0-9]", "", term["value"]) or "b"
            content = json.dumps(doc).encode()
        return decode_results(content, content_type)

    def update(self, sparql: str) -> None:
        self._post(self.update_url, content=urlencode([("update", sparql)]).encode(), headers=_FORM)

    def load(self, data: bytes, fmt: ox.RdfFormat, graph: str, *, atomic: bool = True) -> None:
        triples = [ox.Triple(q.subject, q.predicate, q.object) for q in ox.parse(data, format=fmt)]
        ground = [t for t in triples if not _blank(t)]
        for i in range(0, len(ground), LOAD_CHUNK):
            body = (ox.serialize(ground[i:i + LOAD_CHUNK], format=ox.RdfFormat.N_TRIPLES) or b"").decode()
            self.update(f"INSERT DATA {{ GRAPH <{graph}> {{ {body} }} }}")
        blank = [t for t in triples if _blank(t)]
        if blank:  # all in one template, so each blank node stays one node
            body = (ox.serialize(blank, format=ox.RdfFormat.N_TRIPLES) or b"").decode()
            self.update(f"INSERT {{ GRAPH <{graph}> {{ {body} }} }} WHERE {{}}")


def _blank(t: ox.Triple) -> bool:
    return isinstance(t.subject, ox.BlankNode) or isinstance(t.object, ox.BlankNode)
