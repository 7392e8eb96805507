"""Home-scoped queries on the in-memory copy answer exactly what the store answers, before and after writes."""

from __future__ import annotations

from semantic_twin import codec
from semantic_twin.world import World, with_prefixes
from semantic_twin.home_copy import answers_from_copy

HOME = "paper_lab"
QUERIES = [
    "SELECT ?o ?h WHERE { ?o :canBeHeatedBy ?h }",
    "SELECT DISTINCT ?s ?p ?o WHERE { ?s ?p ?o }",  # DISTINCT: the store's union of graphs repeats shared triples
    "ASK { :Microwave rdfs:subClassOf+ :Heatable }",
    "SELECT ?o WHERE { ?o a :Pickable ; :onTopOf ?t . ?t a :Table }",
    "CONSTRUCT WHERE { ?o :isOpen ?v }",
]


def _rows(result) -> list:
    names = [v.value for v in result.variables]
    # blank node labels differ between stores: compare them as one label
    return sorted(tuple("_:b" if str(s[n]).startswith("_:") else str(s[n]) for n in names) for s in result)


def _from_store(world: World, sparql: str):
    return world.store.query(with_prefixes(sparql), default_graph=[
        codec.home_iri(HOME), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH])


def _same(world: World) -> None:
    for q in QUERIES:
        a, b = world.query(q, home=HOME), _from_store(world, q)
        if q.startswith("ASK"):
            assert bool(a) == bool(b)
        elif q.startswith("CONSTRUCT"):
            assert sorted(map(str, a)) == sorted(map(str, b))
        else:
            rows = _rows(a)
            assert rows == _rows(b) and rows, q


def test_copy_matches_the_store_across_writes(lab: World) -> None:
    _same(lab)
    lab.move(HOME, "cup", {"x": 4.05, "y": -1.40, "z": 0.75})
    lab.sparql_update("DELETE { ?f :isOpen false } INSERT { ?f :isOpen true } WHERE { ?f a :Fridge ; :isOpen false }",
                      home=HOME)
    lab.add(HOME, id="mug9", cls="Mug", pose={"x": 3.2, "y": -3.3, "z": 0.75}, size={"x": 0.09, "y": 0.09, "z": 0.1})
    lab.remove(HOME, "mug9")
    _same(lab)
    assert {str(r["o"]) for r in lab.query("SELECT ?o WHERE { ?o :onTopOf ?t FILTER(STRENDS(STR(?t), 'table1')) }",
                                           home=HOME)} >= {f"<{codec.object_iri(HOME, 'cup')}>"}


def test_queries_naming_graphs_go_to_the_store() -> None:
    assert answers_from_copy("SELECT * WHERE { ?s ?p ?o }")
    assert not answers_from_copy("SELECT * WHERE { GRAPH ?g { ?s ?p ?o } }")
    assert not answers_from_copy("SELECT * FROM <a:b> WHERE { ?s ?p ?o }")
    assert answers_from_copy("SELECT * WHERE { ?s <a:graph> 'GRAPH' }")
