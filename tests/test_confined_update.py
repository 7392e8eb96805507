"""SPARQL updates confined to one home: the live path (WHERE on the store) finds exactly what the scratch copy finds."""

from __future__ import annotations

import pytest

from semantic_twin.errors import InvalidQueryError, TwinError
from semantic_twin.world import World
from semantic_twin.world.confined_update import _decode, _live_changes, _scratch_changes
from semantic_twin.world import with_prefixes
from semantic_twin.world.update_shape import update_shape

HOME = "paper_lab"
G = f"https://w3id.org/semantic-twin/home/{HOME}"
CUP = f"<{G}/cup>"
DBL = "<http://www.w3.org/2001/XMLSchema#double>"

# Updates the live path takes; each must change the same objects, the same way, as on a scratch copy.
LIVE = [
    f'DELETE {{ {CUP} :x ?x }} INSERT {{ {CUP} :x "4.05"^^{DBL} }} WHERE {{ {CUP} :x ?x }}',
    f'DELETE {{ {CUP} :x ?x ; :y ?y }} INSERT {{ {CUP} :x 4.05e0 ; :y "-1.40"^^{DBL} }} WHERE {{ {CUP} :x ?x ; :y ?y }}',
    f'WITH <{G}> DELETE {{ ?o :isFilled ?v }} INSERT {{ ?o :isFilled true }} WHERE {{ ?o a :Cup ; :isFilled ?v }}',
    f'DELETE {{ GRAPH <{G}> {{ ?o :isOpen false }} }} INSERT {{ GRAPH <{G}> {{ ?o :isOpen true }} }} '
    f'WHERE {{ GRAPH <{G}> {{ ?o a :Fridge ; :isOpen false }} }}',
    "DELETE { ?c a :Cup } INSERT { ?c a :Mug } WHERE { ?c a :Cup . FILTER(STRENDS(STR(?c), '/cup')) }",
    f"DELETE WHERE {{ {CUP} ?p ?o }}",
    f'INSERT DATA {{ {CUP} rdfs:label "the blue cup" }}',
    f'INSERT DATA {{ {CUP} rdfs:label "a" }} ; DELETE DATA {{ {CUP} rdfs:label "a" }} ; '
    f'INSERT DATA {{ GRAPH <{G}> {{ {CUP} rdfs:label "b" }} }}',
    'DELETE { ?o rdfs:label ?l } INSERT { ?o rdfs:label "relabelled" } WHERE { ?o a :Drinkware OPTIONAL { ?o rdfs:label ?l } }',
    f"INSERT {{ <{G}/cup2> ?p ?o }} WHERE {{ {CUP} ?p ?o FILTER(?p NOT IN (:onTopOf, :near, :canBeHeatedBy)) }}",
    "INSERT { ?o :isFilled true } WHERE { ?o a :Cup FILTER(false) }",  # no solutions: no change
    f'PREFIX ex: <{G}/> INSERT DATA {{ ex:cup rdfs:label "via a prefix" }}',
    f"DELETE {{ {CUP} :x ?x }} INSERT {{ {CUP} :x 4.1 }} WHERE {{ {CUP} :x ?x }} # a comment with a {{ brace",
]

# Updates the live path refuses (or hands on); the error type must match the scratch copy's.
REFUSED = [
    "INSERT DATA { GRAPH <urn:g> { <urn:a> <urn:b> <urn:c> } }",
    "DELETE WHERE { :Cup ?p ?o }",
    f'DELETE {{ <{G}> rdfs:label ?l }} INSERT {{ <{G}> rdfs:label "renamed" }} WHERE {{ <{G}> rdfs:label ?l }}',
    f'INSERT DATA {{ <{G}/kitchen> rdfs:label "a room" }}',
    f"INSERT DATA {{ {CUP} :isOpen true }}",
    "INSERT DATA { _:b :isOpen true }",
    "INSERT { ?c :isOpen true } WHERE { ?c a :Cup }",
]


def _both(lab: World, sparql: str):
    st = lab._home(HOME)
    text = with_prefixes(sparql)
    live = _live_changes(st, lab.store, text)
    assert live is not None, "the live path should take this shape"
    scratch = _scratch_changes(st, lab.ontology, text)
    return st, live, scratch


@pytest.mark.parametrize("sparql", LIVE)
def test_live_path_matches_the_scratch_copy(lab: World, sparql: str) -> None:
    st, live, scratch = _both(lab, sparql)
    assert live == scratch
    assert _decode(st, lab.ontology, *live) == _decode(st, lab.ontology, *scratch)


@pytest.mark.parametrize("sparql", REFUSED)
def test_refusals_match_the_scratch_copy(lab: World, sparql: str) -> None:
    st = lab._home(HOME)
    text = with_prefixes(sparql)

    def outcome(find):  # the error type either path ends in
        try:
            _decode(st, lab.ontology, *find())
        except TwinError as exc:
            return type(exc)
        return None

    live = outcome(lambda: _live_changes(st, lab.store, text))
    assert live is not None and live == outcome(lambda: _scratch_changes(st, lab.ontology, text))


@pytest.mark.parametrize("sparql, shape", [
    ("LOAD <http://example.org/x>", False),
    ("CLEAR GRAPH <urn:x>", False),
    ("INSERT { ?a ?b ?c } USING <urn:g> WHERE { ?a ?b ?c }", False),
    ("INSERT DATA { <a:b> <a:c> <a:d> } ; DELETE { ?a ?b ?c } WHERE { ?a ?b ?c }", True),
    ('INSERT DATA { <a:b> <a:c> "}" }', True),
    ("INSERT DATA { <a:b> <a:c> <a:d> } WHERE {}", False),
])
def test_update_shapes(sparql: str, shape: bool) -> None:
    assert (update_shape(sparql) is not None) is shape


def test_a_where_after_another_operation_sees_its_change(lab: World) -> None:
    """The live path cannot see an earlier operation's change, so the scratch copy takes this one."""
    changed = lab.sparql_update(f"DELETE DATA {{ {CUP} :isFilled false }} ; INSERT DATA {{ {CUP} :isFilled true }} ; "
                                "DELETE { ?c rdfs:label ?l } INSERT { ?c rdfs:label \"was full\" } "
                                f"WHERE {{ ?c :isFilled true FILTER(?c = {CUP}) OPTIONAL {{ ?c rdfs:label ?l }} }}", home=HOME)
    assert "cup" in changed and lab.get(HOME, "cup").label == "was full"


def test_malformed_where_is_refused(lab: World) -> None:
    with pytest.raises(InvalidQueryError):
        lab.sparql_update("DELETE { ?a :x ?b } WHERE { ?a :x ?b FILTER( }", home=HOME)
