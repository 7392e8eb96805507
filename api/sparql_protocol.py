"""SPARQL 1.1 Protocol parsing: the operation and dataset of a GET or POST request, and Accept negotiation."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qsl

import pyoxigraph as ox

from semantic_twin.objects import ID_PATTERN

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
    ("application/rdf+xml", ox.RdfFormat.RDF_XML),
    ("text/plain", ox.RdfFormat.N_TRIPLES),
    ("application/json", ox.RdfFormat.JSON_LD),
]
FORM = "application/x-www-form-urlencoded"
_ID = re.compile(ID_PATTERN)


class NotAcceptable(Exception):
    """No offered media type is allowed by the Accept header (the message lists the offers)."""


class ProtocolError(Exception):
    """A request that breaks the SPARQL 1.1 Protocol: status, error name and detail."""

    def __init__(self, status: int, error: str, detail: str) -> None:
        super().__init__(detail)
        self.status, self.error, self.detail = status, error, detail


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


@dataclass(frozen=True)
class Operation:
    """One protocol request: the query or update text and its other parameters, in order."""

    text: str
    params: list[tuple[str, str]]

    def values(self, name: str) -> list[str]:
        return [v for k, v in self.params if k == name]


def _bad(detail: str) -> ProtocolError:
    return ProtocolError(400, "InvalidQueryError", detail)


def parse_operation(method: str, content_type: str, query_params: list[tuple[str, str]], body: bytes,
                    kind: str) -> Operation:
    """The `kind` ('query' or 'update') operation of a request, by GET, form POST or direct POST."""
    params = list(query_params)
    if method == "GET":
        ops = [v for k, v in params if k == kind]
        if len(ops) != 1 or not ops[0]:
            raise _bad(f"missing '{kind}' parameter (exactly one)")
        return Operation(ops[0], [(k, v) for k, v in params if k != kind])
    ctype = content_type.split(";")[0].strip().lower()
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise _bad("the request body is not UTF-8") from None
    if ctype == FORM:
        form = parse_qsl(text, keep_blank_values=True)
        ops = [v for k, v in params + form if k == kind]  # one in the URL and one in the body are two
        if len(ops) != 1 or not ops[0]:
            raise _bad(f"send exactly one '{kind}' parameter")
        return Operation(ops[0], [(k, v) for k, v in params + form if k != kind])
    if ctype == f"application/sparql-{kind}":
        if any(k == kind for k, _ in params):
            raise _bad(f"'{kind}' given both in the URL and as the body")
        if not text:
            raise _bad(f"missing '{kind}' (the body is empty)")
        return Operation(text, params)
    raise ProtocolError(415, "UnsupportedMediaType",
                        f"POST a form ({FORM}) or application/sparql-{kind}; got {ctype or 'no Content-Type'}")


@dataclass(frozen=True)
class QueryDataset:
    """The dataset a query names through the protocol: `home`, `default-graph-uri`, `named-graph-uri`."""

    home: str | None
    default_graph: list[str] | None
    named_graphs: list[str] | None


def query_dataset(op: Operation) -> QueryDataset:
    """The protocol dataset of a query, validated (IRIs parse, at most one home, home xor default graphs)."""
    dg, ng = op.values("default-graph-uri"), op.values("named-graph-uri")
    for iri in dg + ng:
        try:
            ox.NamedNode(iri)
        except ValueError as exc:
            raise _bad(f"invalid graph IRI {iri!r}: {exc}") from None
    homes = op.values("home")
    if len(homes) > 1 or (homes and dg):
        raise _bad("give at most one 'home', and not together with default-graph-uri")
    if homes and not _ID.match(homes[0]):
        raise ProtocolError(404, "UnknownHomeError", f"invalid home id {homes[0]!r}")
    return QueryDataset(homes[0] if homes else None, dg or None, ng or None)


def update_target(op: Operation, default_home: str) -> str:
    """The one home an update addresses (`home`, else the default)."""
    if any(k in ("using-graph-uri", "using-named-graph-uri") for k, _ in op.params):
        raise _bad("using-graph-uri / using-named-graph-uri are not supported; updates address one home")
    homes = op.values("home")
    if len(homes) > 1:
        raise _bad("give at most one 'home'")
    target = homes[0] if homes else default_home
    if not _ID.match(target):
        raise ProtocolError(404, "UnknownHomeError", f"invalid home id {target!r}")
    return target


__all__ = ["FORM", "GRAPH_TYPES", "NotAcceptable", "Operation", "ProtocolError", "QueryDataset", "RESULT_TYPES",
           "negotiate", "parse_accept", "parse_operation", "query_dataset", "update_target"]
