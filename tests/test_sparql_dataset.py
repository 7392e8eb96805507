"""The RDF dataset of a query: FROM / FROM NAMED honoured, and the protocol's default-graph-uri / named-graph-uri."""

from __future__ import annotations

import httpx
import pytest
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import Api

from semantic_twin.sparql_text import has_dataset_clause, without_dataset_clause
from semantic_twin.world import World

HOME = "https://w3id.org/semantic-twin/home/paper_lab"
EMPTY = "urn:example:empty"
COUNT = "SELECT (COUNT(*) AS ?n) {} WHERE {{ ?s ?p ?o }}"


def _count(result) -> int:
    return int(next(iter(result))["n"].value)


def test_from_counts_the_home_not_the_store(lab: World) -> None:
    everything = _count(lab.query(COUNT.format("")))
    home = _count(lab.query(COUNT.format(f"FROM <{HOME}>")))
    assert home == len(lab.store.triples(HOME)) and home < everything
    assert not lab.query(f"ASK FROM <{EMPTY}> {{ ?s ?p ?o }}")
    assert lab.query(f"ASK FROM <{HOME}> {{ ?s ?p ?o }}")


def test_from_named(lab: World) -> None:
    rows = lab.query(f"SELECT DISTINCT ?g FROM NAMED <{HOME}> WHERE {{ GRAPH ?g {{ ?s ?p ?o }} }}")
    assert [r["g"].value for r in rows] == [HOME]
    # FROM NAMED alone: the default graph is empty, not the union
    assert not lab.query(f"ASK FROM NAMED <{HOME}> {{ ?s ?p ?o }}")


def test_a_given_dataset_overrides_the_query_s(lab: World) -> None:
    assert not lab.query(f"ASK FROM <{HOME}> {{ ?s ?p ?o }}", default_graph=[EMPTY])


@pytest.mark.parametrize("query, named", [
    ("SELECT * FROM <a:b> WHERE { ?s ?p ?o }", True),
    ("select * from named <a:b> { ?s ?p ?o }", True),
    ("SELECT ?from WHERE { ?s <a:from> ?from }", False),
    ('SELECT * WHERE { ?s ?p "FROM" } # FROM <a:b>', False),
    ("SELECT * WHERE { { SELECT * FROM <a:b> WHERE { ?s ?p ?o } } }", False),  # not allowed there anyway
])
def test_dataset_clause_detection(query: str, named: bool) -> None:
    assert has_dataset_clause(query) is named


@pytest.fixture
def http(api: Api):
    with api.client() as c:
        yield c


def test_protocol_from_and_graph_parameters(http: httpx.Client) -> None:
    def n(params: list[tuple[str, str]]) -> int:
        r = http.get("/sparql", params=params)
        assert r.status_code == 200, r.text
        return int(r.json()["results"]["bindings"][0]["n"]["value"])

    everything = n([("query", COUNT.format(""))])
    home = n([("query", COUNT.format(f"FROM <{HOME}>"))])
    assert 0 < home < everything
    # default-graph-uri overrides FROM
    assert n([("query", COUNT.format(f"FROM <{HOME}>")), ("default-graph-uri", EMPTY)]) == 0
    # default-graph-uri alone: no named graphs
    q = "SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }"
    assert n([("query", q), ("default-graph-uri", HOME)]) == 0
    assert n([("query", q), ("default-graph-uri", HOME), ("named-graph-uri", HOME)]) == home
    r = http.post("/sparql", data={"query": f"ASK FROM <{EMPTY}> {{ ?s ?p ?o }}"})
    assert r.json()["boolean"] is False


def test_dataset_clause_removal() -> None:
    q = "PREFIX x: <a:> SELECT * FROM <a:b> FROM NAMED x:c WHERE { ?s <a:from> ?o }"
    assert without_dataset_clause(q) == "PREFIX x: <a:> SELECT *   WHERE { ?s <a:from> ?o }"
    assert not has_dataset_clause(without_dataset_clause(q))
