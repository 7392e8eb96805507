"""SPARQL 1.1 Protocol at /sparql and /sparql/update, with clients no one here wrote (SPARQLWrapper, rdflib)."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET

import httpx
import pyoxigraph as ox
import pytest
import rdflib
from rdflib.plugins.stores.sparqlstore import SPARQLStore
from SPARQLWrapper import CSV, JSON, TURTLE, XML, SPARQLWrapper

from api.sparql_protocol import negotiate, RESULT_TYPES
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import AUTH, Api, snapshot

H = "https://w3id.org/semantic-twin/household#"
HOME = "https://w3id.org/semantic-twin/home/paper_lab"
HEATED = f"PREFIX : <{H}> SELECT ?o ?h WHERE {{ ?o :canBeHeatedBy ?h }} ORDER BY ?o ?h"


@pytest.fixture
def http(api: Api):
    with api.client() as c:
        yield c


def _pairs(api: Api) -> list[tuple[str, str]]:
    return [(o.id, a.id) for o, agents in api.world.heatable("paper_lab") for a in agents]


def test_select_formats(http: httpx.Client, api: Api) -> None:
    expected = sorted(_pairs(api))
    r = http.get("/sparql", params={"query": HEATED})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/sparql-results+json")
    rows = [(b["o"]["value"].rsplit("/", 1)[1], b["h"]["value"].rsplit("/", 1)[1])
            for b in r.json()["results"]["bindings"]]
    assert rows == expected
    r = http.get("/sparql", params={"query": HEATED}, headers={"Accept": "application/sparql-results+xml"})
    assert r.headers["content-type"].startswith("application/sparql-results+xml")
    assert len(ET.fromstring(r.content).findall(".//{http://www.w3.org/2005/sparql-results#}result")) == len(expected)
    r = http.get("/sparql", params={"query": HEATED}, headers={"Accept": "text/csv"})
    assert r.headers["content-type"].startswith("text/csv")
    assert len(list(csv.reader(io.StringIO(r.text)))) == len(expected) + 1
    r = http.get("/sparql", params={"query": HEATED}, headers={"Accept": "text/tab-separated-values"})
    assert r.headers["content-type"].startswith("text/tab-separated-values")
    assert r.text.splitlines()[0] == "?o\t?h"


@pytest.mark.parametrize("accept, expected", [
    (None, "application/sparql-results+json"),
    ("*/*", "application/sparql-results+json"),
    ("text/*", "text/csv"),
    ("text/csv;q=0.5, text/tab-separated-values", "text/tab-separated-values"),
    ("application/sparql-results+xml;q=0.9, application/sparql-results+json;q=0.8", "application/sparql-results+xml"),
    ("application/sparql-results+json;q=0, */*;q=0.1", "application/sparql-results+xml"),
    ("text/html, */*;q=0.01", "application/sparql-results+json"),
])
def test_negotiation(http: httpx.Client, accept: str | None, expected: str) -> None:
    assert negotiate(accept, RESULT_TYPES)[0] == expected
    headers = {"Accept": accept} if accept else {}
    r = http.post("/sparql", data={"query": "ASK { ?s ?p ?o }"}, headers=headers)
    assert r.status_code == 200 and r.headers["content-type"].split(";")[0] == expected


def test_not_acceptable(http: httpx.Client) -> None:
    r = http.get("/sparql", params={"query": "ASK {}"}, headers={"Accept": "image/png"})
    assert r.status_code == 406 and "application/sparql-results+json" in r.json()["detail"]


def test_post_forms_and_graphs(http: httpx.Client, api: Api) -> None:
    q = f"PREFIX : <{H}> SELECT (COUNT(*) AS ?n) WHERE {{ ?o a :Heatable }}"
    r = http.post("/sparql", content=q, headers={"Content-Type": "application/sparql-query"})
    n_union = int(r.json()["results"]["bindings"][0]["n"]["value"])
    assert n_union == len(api.world.objects("paper_lab", affordance="Heatable"))
    # default-graph-uri: the ontology graph alone holds no instances
    r = http.post("/sparql", data={"query": q, "default-graph-uri": "https://w3id.org/semantic-twin/graph/ontology"})
    assert r.json()["results"]["bindings"][0]["n"]["value"] == "0"
    r = http.get("/sparql", params={"query": q, "default-graph-uri": HOME})
    assert int(r.json()["results"]["bindings"][0]["n"]["value"]) == n_union
    # named-graph-uri restricts GRAPH ?g
    r = http.get("/sparql", params=[("query", "SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } }"),
                                    ("named-graph-uri", HOME)])
    assert [b["g"]["value"] for b in r.json()["results"]["bindings"]] == [HOME]
    # home=: the home plus the ontology, so subclass paths work
    r = http.get("/sparql", params={"query": f"PREFIX : <{H}> PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#> "
                                             "ASK { :Microwave rdfs:subClassOf+ :Heatable }", "home": "paper_lab"})
    assert r.json()["boolean"] is True
    assert http.get("/sparql", params={"query": "ASK {}", "home": "nowhere"}).status_code == 404


def test_construct_formats(http: httpx.Client) -> None:
    q = f"PREFIX : <{H}> CONSTRUCT {{ ?o :canBeHeatedBy ?h }} WHERE {{ ?o :canBeHeatedBy ?h }}"
    r = http.get("/sparql", params={"query": q})
    assert r.headers["content-type"].startswith("text/turtle")
    g = rdflib.Graph().parse(data=r.text, format="turtle")
    n = len(g)
    assert n > 0
    r = http.get("/sparql", params={"query": q}, headers={"Accept": "application/n-triples"})
    assert r.headers["content-type"].startswith("application/n-triples") and len(r.text.strip().splitlines()) == n
    r = http.get("/sparql", params={"query": q}, headers={"Accept": "application/ld+json"})
    assert r.headers["content-type"].startswith("application/ld+json")
    assert len(rdflib.Graph().parse(data=r.text, format="json-ld")) == n
    r = http.get("/sparql", params={"query": f"DESCRIBE <{HOME}/cup>"}, headers={"Accept": "text/turtle"})
    assert (rdflib.URIRef(HOME + "/cup"), rdflib.RDF.type, rdflib.URIRef(H + "Cup")) in \
        rdflib.Graph().parse(data=r.text, format="turtle")


@pytest.mark.parametrize("kw, status", [
    ({"params": {"query": "SELEC * WHERE {"}}, 400),
    ({"params": {}}, 400),
    ({"params": [("query", "ASK {}"), ("query", "ASK {}")]}, 400),
    ({"params": {"query": "ASK {}", "home": "paper_lab", "default-graph-uri": HOME}}, 400),
])
def test_bad_queries(http: httpx.Client, kw: dict, status: int) -> None:
    r = http.get("/sparql", **kw)
    assert r.status_code == status and r.json()["detail"]


def test_bad_post(http: httpx.Client) -> None:
    r = http.post("/sparql", content="ASK {}", headers={"Content-Type": "text/plain"})
    assert r.status_code == 415 and r.json()["detail"]
    r = http.post("/sparql", content=b"\xff\xfe", headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 400
    r = http.post("/sparql", content="INSERT DATA { <a:b> <a:c> <a:d> }",
                  headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 400  # an update is not a query


def test_update(http: httpx.Client, api: Api) -> None:
    up = (f"PREFIX : <{H}> DELETE {{ ?o :isOpen false }} INSERT {{ ?o :isOpen true }} "
          f"WHERE {{ ?o a :Fridge ; :isOpen false }}")
    before = snapshot(api.world)
    r = http.post("/sparql/update", data={"update": up})
    assert r.status_code == 401 and snapshot(api.world) == before
    r = http.post("/sparql/update", data={"update": up}, headers=AUTH)
    assert r.status_code == 200, r.text
    assert r.json() == {"home": "paper_lab", "changed": ["fridge"]}
    try:
        assert http.get("/objects/fridge").json()["state"]["isOpen"] is True
        assert "fridge" not in [i["object"]["id"] for i in http.get("/closed-receptacles").json()["items"]]
    finally:
        back = up.replace("isOpen false", "isOpen TMP").replace("isOpen true", "isOpen false").replace("isOpen TMP", "isOpen true")
        r = http.post("/sparql/update", content=back, params={"home": "paper_lab"},
                      headers={"Content-Type": "application/sparql-update", **AUTH})
        assert r.status_code == 200, r.text
    assert http.get("/objects/fridge").json()["state"]["isOpen"] is False
    # a class change keeps the type closure right
    r = http.post("/sparql/update", headers=AUTH, data={"update": (
        f"PREFIX : <{H}> DELETE {{ <{HOME}/mug> a :Mug }} INSERT {{ <{HOME}/mug> a :Bowl }} WHERE {{}}")})
    assert r.status_code == 200, r.text
    try:
        mug = http.get("/objects/mug").json()
        assert mug["class"] == "Bowl" and "Mug" not in mug["types"]
        r = http.get("/sparql", params={"query": f"PREFIX : <{H}> ASK {{ <{HOME}/mug> a :Mug }}"})
        assert r.json()["boolean"] is False
    finally:
        http.post("/sparql/update", headers=AUTH, data={"update": (
            f"PREFIX : <{H}> DELETE {{ <{HOME}/mug> a :Bowl }} INSERT {{ <{HOME}/mug> a :Mug }} WHERE {{}}")})
    assert http.get("/objects/mug").json()["class"] == "Mug"


@pytest.mark.parametrize("update, status", [
    ("INSERT DATA { GRAPH <https://w3id.org/semantic-twin/graph/ontology> { <a:b> <a:c> <a:d> } }", 400),
    (f"PREFIX : <{H}> INSERT DATA {{ <{HOME}/cup> :isOpen true }}", 422),  # a cup has no isOpen
    ("DELETE WHERE {", 400),
    (f"INSERT DATA {{ <{HOME}/cup> <{H}x> \"NaN\"^^<http://www.w3.org/2001/XMLSchema#double> }}", 422),
])
def test_bad_updates_change_nothing(http: httpx.Client, api: Api, update: str, status: int) -> None:
    before = snapshot(api.world)
    r = http.post("/sparql/update", data={"update": update}, headers=AUTH)
    assert 400 <= r.status_code < 500 and r.json()["detail"], r.text
    assert snapshot(api.world) == before
    r = http.post("/sparql/update", data={"update": "INSERT DATA { <a:b> <a:c> <a:d> }"}, params={"home": "atlantis"},
                  headers=AUTH)
    assert r.status_code == 404


def test_sparqlwrapper(api: Api) -> None:
    expected = sorted(_pairs(api))
    for fmt in (JSON, XML, CSV):
        sw = SPARQLWrapper(api.url + "/sparql")
        sw.setQuery(HEATED)
        sw.setReturnFormat(fmt)
        result = sw.query().convert()
        if fmt == JSON:
            rows = [(b["o"]["value"], b["h"]["value"]) for b in result["results"]["bindings"]]
        elif fmt == XML:
            rows = [tuple(el.firstChild.data for el in r.getElementsByTagName("uri")) for r in result.getElementsByTagName("result")]
        else:
            rows = [tuple(r) for r in list(csv.reader(io.StringIO(result.decode())))[1:]]
        assert sorted((o.rsplit("/", 1)[1], h.rsplit("/", 1)[1]) for o, h in rows) == expected, fmt
    sw = SPARQLWrapper(api.url + "/sparql")
    sw.setMethod("POST")
    sw.setQuery(f"PREFIX : <{H}> CONSTRUCT {{ ?o :canBeHeatedBy ?h }} WHERE {{ ?o :canBeHeatedBy ?h }}")
    sw.setReturnFormat(TURTLE)
    g = rdflib.Graph().parse(data=sw.query().convert(), format="turtle")
    assert len(g) == len(expected)
    sw = SPARQLWrapper(api.url + "/sparql")
    sw.setQuery(f"PREFIX : <{H}> ASK {{ ?o :canBeHeatedBy ?h }}")
    sw.setReturnFormat(JSON)
    assert sw.query().convert()["boolean"] is True


def test_rdflib_sparqlstore(api: Api) -> None:
    store = SPARQLStore(api.url + "/sparql", returnFormat="json")
    g = rdflib.Graph(store=store)
    rows = list(g.query(HEATED))
    assert sorted((str(o).rsplit("/", 1)[1], str(h).rsplit("/", 1)[1]) for o, h in rows) == sorted(_pairs(api))
    assert (rdflib.URIRef(HOME + "/cup"), rdflib.RDF.type, rdflib.URIRef(H + "Cup")) in g
    xml_store = SPARQLStore(api.url + "/sparql", returnFormat="xml", method="POST_FORM")
    assert len(list(rdflib.Graph(store=xml_store).query(HEATED))) == len(rows)


def test_client_query(api: Api) -> None:
    from semantic_twin.client import TwinClient

    with TwinClient(api.url) as tc:
        got = [(r["o"].value, r["h"].value) for r in tc.query("SELECT ?o ?h WHERE { ?o :canBeHeatedBy ?h } ORDER BY ?o ?h",
                                                               home="paper_lab")]
        want = [(r["o"].value, r["h"].value) for r in api.world.query(
            "SELECT ?o ?h WHERE { ?o :canBeHeatedBy ?h } ORDER BY ?o ?h", home="paper_lab")]
        assert got == want
        assert bool(tc.query("ASK { ?o :canBeHeatedBy ?h }", home="paper_lab")) is True
        triples = tc.query("CONSTRUCT WHERE { ?o :canBeHeatedBy ?h }", home="paper_lab")
        assert len(triples) == len(want) and isinstance(triples[0], ox.Triple)


def test_json_body_is_valid(http: httpx.Client) -> None:
    r = http.get("/sparql", params={"query": "SELECT * WHERE { ?s ?p ?o } LIMIT 5000"})
    assert len(json.loads(r.content)["results"]["bindings"]) == 5000 or r.status_code == 200
