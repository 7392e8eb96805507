"""The lexical SPARQL guard: what counts toward the limits, and which SERVICE / LOAD endpoints pass."""

from __future__ import annotations

import pytest

from semantic_twin.sparql_guard import QueryLimits, RefusedQueryError, check
from semantic_twin.sparql_text import iris

LIMITS = QueryLimits(max_depth=8, max_operators=5, service_allow=("http://127.0.0.1:7878/query", "http://kb.local/"))


@pytest.mark.parametrize("text", [
    "SELECT * WHERE { ?s ?p '((((((((((((' }",                    # brackets in strings do not count
    'SELECT * WHERE { ?s ?p """ {{{{{{{{{{ SERVICE <http://evil> """ }',
    "SELECT * WHERE { ?s ?p ?o } # {{{{{{{{{{ LOAD <http://evil>\n",  # nor in comments
    "SELECT * WHERE { ?s <http://x/a(b)> ?o FILTER(?o < 3 && ?o > 1) }",
    "SELECT * WHERE { SERVICE <http://127.0.0.1:7878/query> { ?s ?p ?o } }",
    "SELECT * WHERE { SERVICE SILENT <http://kb.local/sparql> { ?s ?p ?o } }",
    "LOAD <http://kb.local/data.ttl> INTO GRAPH <http://g>",
    "SELECT ?load ?service WHERE { ?load :SERVICE ?service }",     # variables and prefixed names are not keywords
])
def test_accepted(text: str) -> None:
    check(text, LIMITS)


@pytest.mark.parametrize("text, fragment", [
    ("SELECT * WHERE " + "{" * 9 + "}" * 9, "nests brackets more than 8"),
    ("SELECT * WHERE { ?s ?p ?o FILTER(" + " || ".join(["true"] * 7) + ") }", "more than 5 operators"),
    ("SELECT * WHERE { " + " UNION ".join(["{?s ?p ?o}"] * 7) + " }", "more than 5 operators"),
    ("SELECT * WHERE { SERVICE <http://127.0.0.1:7878/query2> { ?s ?p ?o } }", "refused"),  # exact URL only
    ("SELECT * WHERE { SERVICE <http://kb.local.evil/> { ?s ?p ?o } }", "refused"),
    ("SELECT * WHERE { SERVICE ?e { ?s ?p ?o } }", "full <IRI>"),
    ("PREFIX k: <http://kb.local/> SELECT * WHERE { SERVICE k:sparql { ?s ?p ?o } }", "full <IRI>"),
    ("service silent <http://evil/> { }", "refused"),
    ("LOAD <file:///etc/passwd>", "refused"),
    ("LOAD", "names none"),
])
def test_refused(text: str, fragment: str) -> None:
    with pytest.raises(RefusedQueryError, match=fragment):
        check(text, LIMITS)


def test_nothing_is_allowed_by_default() -> None:
    with pytest.raises(RefusedQueryError, match="allows no remote endpoint"):
        check("SELECT * WHERE { SERVICE <http://127.0.0.1:7878/query> { ?s ?p ?o } }", QueryLimits())


def test_iris_skip_strings_and_comments() -> None:
    text = "SELECT * FROM <http://a> WHERE { GRAPH <http://b> { ?s ?p '<http://c>' } } # <http://d>"
    assert iris(text) == ["http://a", "http://b"]
