"""The store backends: bulk loading, typed errors, and decoding SPARQL Protocol answers."""

from __future__ import annotations

import pyoxigraph as ox
import pytest

from semantic_twin.errors import InvalidQueryError
from semantic_twin.store import BULK_MIN_BYTES, EmbeddedStore, decode_results

G = "https://w3id.org/semantic-twin/home/bulk"


def test_bulk_load_keeps_every_triple() -> None:
    n_lines = BULK_MIN_BYTES // 400  # long lines, enough bytes to take the bulk loader
    pad = "x" * 360
    lines = [f'<urn:s{n}> <urn:p> "{n} \\u00e9 with spaces {pad}"@en .\n' for n in range(n_lines)]
    data = "".join(lines).encode()
    assert len(data) >= BULK_MIN_BYTES
    store = EmbeddedStore(None)
    store.load(data, ox.RdfFormat.N_TRIPLES, G, atomic=False)
    rows = list(store.query(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{G}> {{ ?s ?p ?o }} }}"))
    assert int(rows[0]["n"].value) == n_lines
    assert store.values("urn:s7", "urn:p", G) == [f"7 é with spaces {pad}"]


def test_broken_bulk_load_is_a_typed_error() -> None:
    data = b"<urn:a> <urn:b> <urn:c> .\n" * 1000 + b"<urn:broken\n"
    with pytest.raises(InvalidQueryError):
        EmbeddedStore(None).load(data, ox.RdfFormat.N_TRIPLES, G, atomic=False)


def test_protocol_answers_are_decoded_by_media_type() -> None:
    select = b'{"head":{"vars":["x"]},"results":{"bindings":[{"x":{"type":"uri","value":"urn:a"}}]}}'
    rows = list(decode_results(select, "application/sparql-results+json; charset=utf-8"))
    assert rows[0]["x"] == ox.NamedNode("urn:a")
    assert bool(decode_results(b'{"head":{},"boolean":true}', "application/sparql-results+json")) is True
    triples = decode_results(b"<urn:a> <urn:b> <urn:c> .\n", "application/n-triples")
    assert triples == [ox.Triple(ox.NamedNode("urn:a"), ox.NamedNode("urn:b"), ox.NamedNode("urn:c"))]
    assert decode_results(b"<html/>", "text/html") is None
    with pytest.raises(SyntaxError):
        decode_results(b'{"head":{"vars":["x"]},"results":{"bindi', "application/sparql-results+json")
