"""SPARQL on a world: queries (home-scoped ones on an in-memory copy) and updates confined to one home."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from .. import codec
from ..codec import home_iri
from ..errors import InvalidQueryError
from ..home_copy import HomeCopy, answers_from_copy
from ..ontology import H, RDFS, Ontology
from ..store import QueryResult, Store
from .confined_update import confined_changes
from .image import HomeState
from .query_image import copy_of_state

PREFIXES = f"PREFIX : <{H}>\nPREFIX rdfs: <{RDFS}>\n"


def with_prefixes(sparql: str) -> str:
    """The query with the household prefixes declared, unless it declares `:` itself."""
    return PREFIXES + sparql if "PREFIX :" not in sparql else sparql


class SparqlAccess:
    """The part of `World` that answers SPARQL and applies confined SPARQL updates."""

    store: Store
    ontology: Ontology
    _lock: threading.RLock
    _query_image: HomeCopy | None
    _home: Callable[[str], HomeState]
    _apply: Callable[..., Any]

    def query(self, sparql: str, *, home: str | None = None, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None) -> QueryResult:
        """Run a SPARQL SELECT/ASK/CONSTRUCT/DESCRIBE; by default over the union of all graphs.

        With `home`, the default graph is that home plus the ontology (asserted and inferred); on the
        embedded store such a query without GRAPH or FROM runs on an in-memory copy (see `home_copy`).
        """
        text = with_prefixes(sparql)
        if home is not None:
            st = self._home(home)
            if self.store.generation is not None and default_graph is None and named_graphs is None \
                    and answers_from_copy(text):
                try:
                    return self._copy_of(st).store.query(text)
                except SyntaxError as exc:
                    raise InvalidQueryError(f"malformed SPARQL query: {exc}") from exc
            default_graph = [home_iri(home), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH]
        return self.store.query(text, default_graph=default_graph, named_graphs=named_graphs,
                                union_default_graph=default_graph is None)

    def _copy_of(self, st: HomeState) -> HomeCopy:
        with self._lock:
            copy = self._query_image
            if copy is None or copy.home != st.id or copy.revision != st.revision:
                copy = self._query_image = copy_of_state(st, self.ontology)
            return copy

    def sparql_update(self, sparql: str, *, home: str) -> list[str]:
        """Apply a SPARQL update confined to one home graph, re-deriving what it changed; return changed ids.

        Its concrete changes are found first (see `confined_update`) and validated; they are then written
        back as one transaction with type closures, relations and thermal links re-derived.
        """
        with self._lock, self.store.write_lock:
            st = self._home(home)
            changed, extras = confined_changes(st, self.ontology, self.store, with_prefixes(sparql))
            if changed:
                self._apply(st, changed, extras, source="sparql")
            return sorted(changed)


__all__ = ["PREFIXES", "SparqlAccess", "with_prefixes"]
