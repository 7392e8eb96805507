"""A fleet of SPARQL servers as one store: each home lives on one server, found in a directory graph.

The directory is the graph <https://w3id.org/semantic-twin/graph/fleet> on the first server of the
list: one triple `<home graph> twin:storedOn "server URL"` per home. It is the only shared state, so
API processes stay stateless (each caches what it has read; a home never moves while it exists).
A new home goes to the server holding the fewest homes (ties: the earlier in the list), when its
first write arrives. Every server holds its own copy of the ontology graphs.

What is routed where: a call naming a home graph (a write, a home-scoped query, `values`,
`triples`, `commit`) goes to that home's server; a write to the ontology graphs goes to every
server; a query naming no home runs on every server and the answers are concatenated (so
aggregates, ORDER BY, LIMIT and joins apply per server).
"""

from __future__ import annotations

import json
import re
import threading
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import pyoxigraph as ox

from .codec import EVENTS_NS, HOME_NS, INFERRED_GRAPH, ONTOLOGY_GRAPH, TWIN
from .errors import InvalidQueryError
from .store import QueryResult, Revision, Store

DIRECTORY_GRAPH = "https://w3id.org/semantic-twin/graph/fleet"
STORED_ON = TWIN + "storedOn"
_IRI = re.compile(r"<(https://w3id\.org/semantic-twin/(?:home|graph)/[^>]*)>")


def home_of_graph(iri: str) -> str | None:
    """The home id an IRI of the home (or its events graph) belongs to (None outside both namespaces)."""
    for ns in (HOME_NS, EVENTS_NS):
        if iri.startswith(ns):
            return iri[len(ns):].split("/", 1)[0].split("#", 1)[0] or None
    return None


class FleetStore:
    """Several stores (`names[i]` is the URL of `stores[i]`) seen as one; see the module doc."""

    def __init__(self, stores: Sequence[Store], names: Sequence[str]) -> None:
        if not stores or len(stores) != len(names):
            raise ValueError("a fleet needs one name per store")
        self.stores, self.names = list(stores), list(names)
        self.write_lock = threading.RLock()
        self.generation = None  # other processes write too
        self.path: Path | None = None
        self.snapshot_dir: Path | None = None
        self._placed: dict[str, int] = {}
        self._lock = threading.Lock()

    # --- the directory ---------------------------------------------------------------------------
    def _read_placement(self, home: str) -> int | None:
        g = HOME_NS + home
        urls = self.stores[0].values(g, STORED_ON, DIRECTORY_GRAPH)
        known = [u for u in urls if u in self.names]
        # Two processes placing one home at once can both write: the first URL in sorted order wins for all.
        return self.names.index(min(known)) if known else None

    def store_index(self, home: str, *, place: bool) -> int | None:
        """The index of the store holding `home`; with `place`, a new home is placed first."""
        with self._lock:
            if home in self._placed:
                return self._placed[home]
        found = self._read_placement(home)
        if found is None and place:
            counts = [0] * len(self.stores)
            rows = self.stores[0].query(f"SELECT ?u WHERE {{ GRAPH <{DIRECTORY_GRAPH}> {{ ?h <{STORED_ON}> ?u }} }}")
            for r in rows:  # type: ignore[union-attr]
                if r["u"].value in self.names:
                    counts[self.names.index(r["u"].value)] += 1
            target = min(range(len(counts)), key=lambda i: (counts[i], i))
            g = HOME_NS + home
            self.stores[0].update(
                f'INSERT {{ GRAPH <{DIRECTORY_GRAPH}> {{ <{g}> <{STORED_ON}> "{self.names[target]}" }} }} '
                f"WHERE {{ FILTER NOT EXISTS {{ GRAPH <{DIRECTORY_GRAPH}> {{ <{g}> <{STORED_ON}> ?u }} }} }}")
            found = self._read_placement(home)
        if found is not None:
            with self._lock:
                self._placed[home] = found
        return found

    def forget(self, home: str) -> None:
        """Remove a dropped home from the directory."""
        g = HOME_NS + home
        self.stores[0].update(f"DELETE WHERE {{ GRAPH <{DIRECTORY_GRAPH}> {{ <{g}> <{STORED_ON}> ?u }} }}")
        with self._lock:
            self._placed.pop(home, None)

    # --- routing ---------------------------------------------------------------------------------
    def _homes_in(self, iris: Sequence[str]) -> set[str]:
        return {h for h in (home_of_graph(i) for i in iris) if h is not None}

    def _one(self, homes: set[str], *, place: bool) -> Store | None:
        if len(homes) > 1:
            raise InvalidQueryError("on a fleet of stores, one operation addresses one home: "
                                    f"this one names {', '.join(sorted(homes))}")
        if not homes:
            return None
        i = self.store_index(next(iter(homes)), place=place)
        return self.stores[i] if i is not None else None

    def _for_graph(self, graph: str, *, place: bool) -> Store | None:
        home = home_of_graph(graph)
        return self._one({home}, place=place) if home is not None else None

    def query(self, sparql: str, *, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None, union_default_graph: bool = False) -> QueryResult:
        homes = self._homes_in((default_graph or []) + (named_graphs or []))
        if not homes:
            homes = self._homes_in(_IRI.findall(sparql))
        store = self._one(homes, place=False) if len(homes) == 1 else None
        kw: dict[str, Any] = dict(default_graph=default_graph, named_graphs=named_graphs,
                                  union_default_graph=union_default_graph)
        if store is not None:
            return store.query(sparql, **kw)
        if len(homes) == 1:  # a home no store holds: it is empty everywhere, ask the first
            return self.stores[0].query(sparql, **kw)
        answers = [s.query(sparql, **kw) for s in self.stores]
        return _concatenate(answers, every=set(_IRI.findall(sparql)) <= {ONTOLOGY_GRAPH, INFERRED_GRAPH})

    def update(self, sparql: str) -> None:
        homes = self._homes_in(_IRI.findall(sparql))
        store = self._one(homes, place=True)
        for s in [store] if store is not None else self.stores:
            s.update(sparql)
        dropped = re.match(r"DROP GRAPH <([^>]*)>\s*(;|$)", sparql.strip())
        if dropped and home_of_graph(dropped.group(1)) is not None:  # World.drop_home: the home is gone
            self.forget(home_of_graph(dropped.group(1)))  # type: ignore[arg-type]

    def values(self, subject: str, predicate: str, graph: str) -> list[str]:
        store = self._for_graph(graph, place=False)
        if store is None and home_of_graph(graph) is not None:
            return []
        return (store or self.stores[0]).values(subject, predicate, graph)

    def triples(self, graph: str) -> list[ox.Triple]:
        store = self._for_graph(graph, place=False)
        if store is None and home_of_graph(graph) is not None:
            return []
        return (store or self.stores[0]).triples(graph)

    def load(self, data: bytes, fmt: ox.RdfFormat, graph: str, *, atomic: bool = True) -> None:
        store = self._for_graph(graph, place=True)
        for s in [store] if store is not None else self.stores:
            s.load(data, fmt, graph, atomic=atomic)

    def commit(self, graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
               beside: tuple[str, str] = ("", "")) -> bool:
        store = self._for_graph(graph, place=False)
        if store is None:
            raise InvalidQueryError(f"<{graph}> is not a home on this fleet")
        return store.commit(graph, revision, deletes, inserts, beside)  # a home's events live beside it

    @contextmanager
    def time_limit(self, seconds: float) -> Iterator[None]:
        with ExitStack() as stack:
            for s in self.stores:
                stack.enter_context(s.time_limit(seconds))
            yield

    def close(self) -> None:
        for s in self.stores:
            s.close()


def _concatenate(answers: list[QueryResult], *, every: bool) -> QueryResult:
    """One answer from every store's: solutions and triples concatenated; ASK true if any (all, with `every`)."""
    first = answers[0]
    if isinstance(first, ox.QueryBoolean):
        flags = [bool(a) for a in answers]
        value = all(flags) if every else any(flags)
        return ox.parse_query_results(json.dumps({"head": {}, "boolean": value}).encode(),
                                      format=ox.QueryResultsFormat.JSON)
    if isinstance(first, ox.QuerySolutions):
        names: list[str] = []
        bindings: list[dict[str, Any]] = []
        for a in answers:
            doc = json.loads(a.serialize(format=ox.QueryResultsFormat.JSON))  # type: ignore[union-attr, arg-type]
            names += [v for v in doc["head"].get("vars", []) if v not in names]
            bindings += doc["results"]["bindings"]
        return ox.parse_query_results(json.dumps({"head": {"vars": names}, "results": {"bindings": bindings}}).encode(),
                                      format=ox.QueryResultsFormat.JSON)
    return [t for a in answers for t in a]  # type: ignore[union-attr]
