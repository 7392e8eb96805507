"""The W3C SPARQL 1.1 Protocol tests (vendored in tests/w3c_protocol, see its README), run against a real server."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pyoxigraph as ox
import pytest
import rdflib
from api_fixtures import AUTH, TOKEN, UvicornThread
from rdflib.collection import Collection

from api.app import create_app
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World

HERE = Path(__file__).parent / "w3c_protocol"
MF = rdflib.Namespace("http://www.w3.org/2001/sw/DataAccess/tests/test-manifest#")
HT = rdflib.Namespace("http://www.w3.org/2011/http#")
CNT = rdflib.Namespace("http://www.w3.org/2011/content#")
UT = rdflib.Namespace("http://www.w3.org/2009/sparql/tests/test-update#")

_ONE_HOME = "an update outside one home (updates are confined to one home graph)"
LEFT_OUT = {
    "update_dataset_default_graph": "using-graph-uri: " + _ONE_HOME + "; answered 400",
    "update_dataset_default_graphs": "using-graph-uri: " + _ONE_HOME + "; answered 400",
    "update_dataset_named_graphs": "using-named-graph-uri: " + _ONE_HOME + "; answered 400",
    "update_dataset_full": "using-graph-uri: " + _ONE_HOME + "; answered 400",
    "update_post_form": "CLEAR ALL: " + _ONE_HOME,
    "update_post_direct": "CLEAR ALL: " + _ONE_HOME,
    "update_base_uri": "writes <http://example.org/protocol-base-test/>: " + _ONE_HOME
                       + " (the base IRI itself is tested in test_sparql_clients.test_base_iri)",
}

GRAPH = rdflib.Graph().parse(HERE / "manifest.ttl", format="turtle", publicID="http://example/protocol/manifest.ttl")
TESTS = sorted(str(t).split("#")[1] for t in GRAPH.subjects(rdflib.RDF.type, MF.ProtocolTest))


def _test(name: str) -> rdflib.URIRef:
    return next(t for t in GRAPH.subjects(rdflib.RDF.type, MF.ProtocolTest) if str(t).endswith("#" + name))


@pytest.fixture(scope="module")
def server(ontology: Ontology) -> Iterator[str]:
    world = World(EmbeddedStore(None), ontology)
    world.load_bundled_scene("paper_lab")
    for t in GRAPH.subjects(rdflib.RDF.type, MF.ProtocolTest):  # the graphs the tests' data names
        for gd in GRAPH.objects(t, UT.graphData):
            graph, label = GRAPH.value(gd, UT.graph), str(GRAPH.value(gd, rdflib.RDFS.label))
            if not world.store.query(f"ASK {{ GRAPH <{label}> {{ ?s ?p ?o }} }}"):
                data = (HERE / Path(urlsplit(str(graph)).path).name).read_bytes()
                world.store.load(data, ox.RdfFormat.N_TRIPLES, label)
    with UvicornThread(create_app(world, token=TOKEN)) as running:
        yield running.url
    world.close()


def test_every_left_out_test_exists() -> None:
    assert set(LEFT_OUT) <= set(TESTS) and len(TESTS) == 34


@pytest.mark.parametrize("name", [t for t in TESTS if t not in LEFT_OUT])
def test_w3c_protocol(server: str, name: str) -> None:
    action = GRAPH.value(_test(name), MF.action)
    for req in Collection(GRAPH, GRAPH.value(action, HT.requests)):
        method = str(GRAPH.value(req, HT.methodName))
        path = str(GRAPH.value(req, HT.absolutePath))
        headers = {}
        if (hs := GRAPH.value(req, HT.headers)) is not None:
            headers = {str(GRAPH.value(h, HT.fieldName)): str(GRAPH.value(h, HT.fieldValue)) for h in Collection(GRAPH, hs)}
        body_node = GRAPH.value(req, HT.body)
        text = str(GRAPH.value(body_node, CNT.chars)) if body_node is not None else ""
        ctype = headers.get("content-type", "")
        body = text.encode("utf-16") if "UTF-16" in ctype else text.encode()
        is_update = "update=" in path or text.startswith("update=") or "sparql-update" in ctype
        url = server + ("/sparql/update" if is_update else "/sparql") + path[len("/sparql/"):]
        if is_update:
            headers.update(AUTH)
        r = httpx.request(method, url, headers=headers, content=body if body_node is not None else None)
        resp = GRAPH.value(req, HT.resp)
        codes = {str(s).rsplit("StatusCode", 1)[1][0] for s in GRAPH.objects(resp, MF.expectedStatus)}
        assert str(r.status_code)[0] in codes, f"{name}: {method} {path}: {r.status_code} {r.text[:300]}"
        expected = GRAPH.value(resp, MF.expectedBoolean)
        fmt = str(GRAPH.value(resp, MF.expectedFormat) or "")
        media = r.headers.get("content-type", "").split(";")[0]
        if fmt == "boolean":
            assert media in ("application/sparql-results+json", "application/sparql-results+xml"), media
        elif fmt == "tabular":
            assert media in ("application/sparql-results+json", "application/sparql-results+xml", "text/csv",
                             "text/tab-separated-values"), media
        elif fmt == "RDF":
            assert media in ("text/turtle", "application/n-triples", "application/rdf+xml", "application/ld+json"), media
            rdflib.Graph().parse(data=r.content, format={"text/turtle": "turtle", "application/n-triples": "nt",
                                                         "application/rdf+xml": "xml",
                                                         "application/ld+json": "json-ld"}[media])
        if expected is not None:
            assert json.loads(r.content)["boolean"] is expected.toPython(), f"{name}: {r.text[:300]}"
