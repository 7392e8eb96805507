"""An in-memory copy of one home for home-scoped SPARQL: the home and the ontology in one default graph.

On the embedded store a home-scoped query's default graph is the union of three graphs (the home,
the ontology, its inferred subclass edges), which pyoxigraph evaluates 3-4x slower than one graph,
and the on-disk store is 2-3x slower than memory on broad scans. The copy is built on the first
home-scoped query (O(home), once) and kept in step with every write through this world (O(change)).
"""

from __future__ import annotations

from collections.abc import Sequence

import pyoxigraph as ox

from .. import codec
from ..codec import home_iri
from ..ontology import Ontology
from ..sparql_text import has_dataset_clause, tokens
from ..store import QueryResult
from .image import HomeState, home_ntriples
from .ontology_graphs import inferred_ntriples


def answers_from_copy(sparql: str) -> bool:
    """Whether a home-scoped query can run on the copy: it names no dataset and no GRAPH (the copy has one graph)."""
    return not has_dataset_clause(sparql) and not any(
        kind == "word" and tok.upper() == "GRAPH" for kind, tok, _, _ in tokens(sparql))


class QueryImage:
    """One home (at `revision`) plus the ontology, asserted and inferred, in the default graph of a memory store."""

    def __init__(self, st: HomeState, onto: Ontology) -> None:
        g = home_iri(st.id)
        self.home, self.revision = st.id, st.revision
        self._store = ox.Store()
        lines = home_ntriples(st) + inferred_ntriples(onto)
        lines += [f'<{g}> <{codec.REVISION}> "{r}" .' for r in st.revision.split("|")]
        lines.append(f'<{codec.ONTOLOGY_GRAPH}> <{codec.TWIN}contentHash> "{onto.content_hash}" .')
        self._store.bulk_load("\n".join(lines).encode(), format=ox.RdfFormat.N_TRIPLES)
        self._store.extend(ox.Quad(t.subject, t.predicate, t.object) for t in onto.triples)

    def query(self, sparql: str) -> QueryResult:
        try:
            return self._store.query(sparql)
        except SyntaxError as exc:
            from ..errors import InvalidQueryError

            raise InvalidQueryError(f"malformed SPARQL query: {exc}") from exc

    def apply(self, old_revision: str, new_revision: str, deletes: Sequence[str], inserts: Sequence[str]) -> None:
        """Apply a committed write (N-Triples facts) and move the revision."""
        g = home_iri(self.home)
        old = " ".join(f'<{g}> <{codec.REVISION}> "{r}" .' for r in old_revision.split("|"))
        self._store.update(f"DELETE DATA {{ {old} {' '.join(deletes)} }} ;\n"
                           f"INSERT DATA {{ <{g}> <{codec.REVISION}> \"{new_revision}\" . {' '.join(inserts)} }}")
        self.revision = new_revision
