"""The endpoint with clients no one here wrote, at their defaults: SPARQLWrapper in every return format, rdflib's
SPARQLStore and SPARQLUpdateStore; plus the base IRI and the one-operation rule of the protocol."""

from __future__ import annotations

import csv
import io
import json

import httpx
import pytest
import rdflib
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import AUTH, Api
from rdflib.plugins.stores.sparqlstore import SPARQLStore, SPARQLUpdateStore
from SPARQLWrapper import CSV, JSON, JSONLD, N3, RDF, RDFXML, TSV, TURTLE, XML, SPARQLWrapper

H = "https://w3id.org/semantic-twin/household#"
HOME = "https://w3id.org/semantic-twin/home/paper_lab"
HEATED = f"PREFIX : <{H}> SELECT ?o ?h WHERE {{ ?o :canBeHeatedBy ?h }}"
CONSTRUCT = f"PREFIX : <{H}> CONSTRUCT {{ ?o :canBeHeatedBy ?h }} WHERE {{ ?o :canBeHeatedBy ?h }}"


def _pairs(api: Api) -> set[tuple[str, str]]:
    return {(f"{HOME}/{o.id}", f"{HOME}/{a.id}") for o, agents in api.world.heatable("paper_lab") for a in agents}


def _wrapper(api: Api, query: str, fmt: str) -> object:
    sw = SPARQLWrapper(api.url + "/sparql")
    sw.setQuery(query)
    sw.setReturnFormat(fmt)
    return sw.query().convert()


@pytest.mark.parametrize("fmt", [JSON, XML, CSV, TSV])
def test_sparqlwrapper_select(api: Api, fmt: str) -> None:
    result = _wrapper(api, HEATED, fmt)
    if fmt == JSON:
        rows = {(b["o"]["value"], b["h"]["value"]) for b in result["results"]["bindings"]}  # type: ignore[index]
    elif fmt == XML:
        rows = {tuple(u.firstChild.data for u in r.getElementsByTagName("uri"))  # type: ignore[attr-defined]
                for r in result.getElementsByTagName("result")}  # type: ignore[attr-defined]
    else:
        text = result.decode()  # type: ignore[attr-defined]
        reader = csv.reader(io.StringIO(text), delimiter="," if fmt == CSV else "\t")
        rows = {tuple(c.strip("<>") for c in r) for r in list(reader)[1:]}
    assert rows == _pairs(api)


@pytest.mark.parametrize("fmt", [JSON, XML])
def test_sparqlwrapper_ask(api: Api, fmt: str) -> None:
    result = _wrapper(api, f"PREFIX : <{H}> ASK {{ ?o :canBeHeatedBy ?h }}", fmt)
    if fmt == JSON:
        assert result["boolean"] is True  # type: ignore[index]
    else:
        assert result.getElementsByTagName("boolean")[0].firstChild.data == "true"  # type: ignore[attr-defined]


@pytest.mark.parametrize("fmt", [TURTLE, N3, XML, RDF, RDFXML, JSONLD])
def test_sparqlwrapper_construct(api: Api, fmt: str) -> None:
    for query in (CONSTRUCT, f"DESCRIBE <{HOME}/cup>"):
        g = _wrapper(api, query, fmt)
        if not isinstance(g, rdflib.Graph):  # bytes for Turtle, N3, JSON-LD and RDF (which sends Accept */*)
            g = rdflib.Graph().parse(data=g, format={TURTLE: "turtle", N3: "n3", JSONLD: "json-ld", RDF: "turtle"}[fmt])
        if query == CONSTRUCT:
            assert {(str(s), str(o)) for s, _, o in g} == _pairs(api)
        else:
            assert (rdflib.URIRef(f"{HOME}/cup"), rdflib.RDF.type, rdflib.URIRef(H + "Cup")) in g


def test_rdflib_sparqlstore_defaults(api: Api) -> None:
    g = rdflib.Graph(store=SPARQLStore(api.url + "/sparql"))  # XML results, GET
    assert {(str(o), str(h)) for o, h in g.query(HEATED)} == _pairs(api)
    assert bool(g.query(f"PREFIX : <{H}> ASK {{ ?o :canBeHeatedBy ?h }}").askAnswer)
    constructed = g.query(CONSTRUCT).graph  # asks for RDF/XML
    assert {(str(s), str(o)) for s, _, o in constructed} == _pairs(api)
    assert (rdflib.URIRef(f"{HOME}/cup"), rdflib.RDF.type, rdflib.URIRef(H + "Cup")) in g


def test_rdflib_sparqlupdatestore_defaults(api: Api) -> None:
    store = SPARQLUpdateStore(api.url + "/sparql", api.url + "/sparql/update", headers=dict(AUTH))
    g = rdflib.Graph(store=store, identifier=rdflib.URIRef(HOME))
    cup, label = rdflib.URIRef(f"{HOME}/cup"), rdflib.RDFS.label
    g.add((cup, label, rdflib.Literal("the cup by the window")))
    try:
        assert api.world.get("paper_lab", "cup").label == "the cup by the window"
        assert (cup, label, rdflib.Literal("the cup by the window")) in g
    finally:
        g.remove((cup, label, rdflib.Literal("the cup by the window")))
    assert api.world.get("paper_lab", "cup").label != "the cup by the window"


@pytest.fixture
def http(api: Api):
    with api.client() as c:
        yield c


def test_base_iri(http: httpx.Client, api: Api) -> None:
    def iri(params: dict[str, str]) -> str:
        r = http.get("/sparql", params={"query": "SELECT (<x> AS ?i) WHERE {}", **params})
        assert r.status_code == 200, r.text
        return json.loads(r.content)["results"]["bindings"][0]["i"]["value"]

    assert iri({}) == api.url + "/x"  # resolved against the endpoint URL, <.../sparql>
    assert iri({"home": "paper_lab"}) == HOME + "/x"  # the home's IRI, so <cup> is its cup
    r = http.get("/sparql", params={"query": "ASK { <cup> a ?c }", "home": "paper_lab"})
    assert r.json()["boolean"] is True
    r = http.post("/sparql/update", params={"home": "paper_lab"}, headers=AUTH,
                  data={"update": 'INSERT DATA { <cup> <http://www.w3.org/2000/01/rdf-schema#label> "relative" }'})
    assert r.status_code == 200 and r.json()["changed"] == ["cup"], r.text
    assert api.world.get("paper_lab", "cup").label == "relative"


@pytest.mark.parametrize("kind, path", [("query", "/sparql"), ("update", "/sparql/update")])
def test_two_operations_are_refused(http: httpx.Client, api: Api, kind: str, path: str) -> None:
    text = "ASK {}" if kind == "query" else "INSERT DATA { <a:b> <a:c> <a:d> }"
    r = http.post(path, params={kind: text}, data={kind: text}, headers=AUTH)
    assert r.status_code == 400 and r.json()["detail"], r.text
    r = http.get(path, params=[(kind, text), (kind, text)], headers=AUTH)
    assert r.status_code in (400, 405), r.text
