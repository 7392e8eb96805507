"""An in-memory copy of one home graph plus the ontology (asserted and inferred) in one default graph.

On the embedded store a home-scoped query's default graph is the union of three graphs (the home,
the ontology, its inferred subclass edges), which pyoxigraph evaluates 1.5-3.7x slower than the home
graph alone, and the on-disk store 2.7-4.2x slower than memory (Q1-Q4 at 10k objects,
bench/sparql_dataset.py, docs/BENCHMARKS.md). A copy is built once, O(home), and then kept at the
home's revision by replaying each write, O(change).
"""

from __future__ import annotations

from collections.abc import Sequence

import pyoxigraph as ox

from . import codec
from .codec import home_iri
from .sparql_text import has_dataset_clause, tokens
from .store import Revision


def answers_from_copy(sparql: str) -> bool:
    """Whether a home-scoped query can run on a copy: it names no dataset and no GRAPH (a copy has one graph)."""
    return not has_dataset_clause(sparql) and not any(
        kind == "word" and tok.upper() == "GRAPH" for kind, tok, _, _ in tokens(sparql))


class HomeCopy:
    """One home at `revision`, and the ontology, in the default graph of `store` (a memory store)."""

    def __init__(self, home: str, revision: str, store: ox.Store) -> None:
        self.home, self.revision, self.store = home, revision, store

    @classmethod
    def from_store(cls, source: ox.Store, home: str) -> HomeCopy | None:
        """The copy of what `source` holds of a home and the ontology; None if the home has no revision there.

        The graphs are copied as N-Triples inside pyoxigraph, with no Python object per triple: at 10k
        objects, beside a busy thread, 1.9-3.3 s against 31-32 s for a copy quad by quad through Python.
        """
        graphs = (home_iri(home), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH)
        data = b"".join(source.dump(format=ox.RdfFormat.N_TRIPLES, from_graph=ox.NamedNode(g)) or b"" for g in graphs)
        store = ox.Store()
        store.bulk_load(data, format=ox.RdfFormat.N_TRIPLES)
        revisions = [q.object.value for q in store.quads_for_pattern(
            ox.NamedNode(graphs[0]), ox.NamedNode(codec.REVISION), None) if isinstance(q.object, ox.Literal)]
        return cls(home, "|".join(revisions), store) if revisions else None

    def apply(self, old_revision: str, new_revision: str, deletes: Sequence[str], inserts: Sequence[str]) -> None:
        """Apply a committed write (N-Triples facts) and move the revision."""
        rev = Revision(home_iri(self.home), codec.REVISION, tuple(old_revision.split("|")), new_revision)
        self.store.update(f"DELETE DATA {{ {rev.facts(rev.old)} {' '.join(deletes)} }} ;\n"
                          f"INSERT DATA {{ {rev.facts([rev.new])} {' '.join(inserts)} }}")
        self.revision = new_revision


__all__ = ["HomeCopy", "answers_from_copy"]
