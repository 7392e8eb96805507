"""Triple-store backends: the embedded pyoxigraph Store and a remote SPARQL 1.1 server."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, NamedTuple, Protocol, Union

import httpx
import pyoxigraph as ox

from .errors import InvalidQueryError, QueryTimeoutError, StoreError, WriteConflictError
from .sparql_text import has_dataset_clause

QueryResult = Union[ox.QuerySolutions, ox.QueryBoolean, list[ox.Triple], ox.QueryTriples]


class Revision(NamedTuple):
    """The fact a conditional write is guarded by: `<subject> <predicate> "old"` becomes `"new"`."""

    subject: str
    predicate: str
    old: tuple[str, ...]
    new: str

    def facts(self, values: Sequence[str]) -> str:
        """N-Triples text of the revision triples holding `values`."""
        return " ".join(f'<{self.subject}> <{self.predicate}> "{v}" .' for v in values)


class Store(Protocol):
    """What the world model needs from a triple store; every method is one transaction."""

    @property
    def write_lock(self) -> AbstractContextManager[Any]:
        """Held around a read-modify-write sequence so this process's writers do not interleave."""
        ...

    @property
    def generation(self) -> int | None:
        """A counter of the writes made through this object, or None when other processes may write too."""
        ...

    @property
    def path(self) -> Path | None:
        """The store's directory on this machine's disk (None: in memory, or behind a server)."""
        ...

    @property
    def snapshot_dir(self) -> Path | None:
        """Where image snapshots may be kept beside the store (None: nowhere)."""
        ...

    def query(self, sparql: str, *, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None, union_default_graph: bool = False) -> QueryResult:
        """Run a query. `default_graph` / `named_graphs` (None: not given) override the query's FROM / FROM NAMED;
        `union_default_graph` makes the default graph the union of all graphs, unless a dataset is given or
        the query names its own."""
        ...

    def update(self, sparql: str) -> None: ...

    def values(self, subject: str, predicate: str, graph: str) -> list[str]:
        """The values of one (subject, predicate) in a graph, sorted."""
        ...

    def triples(self, graph: str) -> list[ox.Triple]:
        """Every triple of one graph."""
        ...

    def load(self, data: bytes, fmt: ox.RdfFormat, graph: str, *, atomic: bool = True) -> None: ...

    def commit(self, graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
               beside: tuple[str, str] = ("", "")) -> bool:
        """Delete and insert N-Triples facts in `graph` only if its revision is still `revision.old`.

        `beside`: (delete, insert) quad blocks (`GRAPH <g> { … }`) of other graphs written in the same
        update, under the same condition (a home's events).

        True: the write landed and the graph is at `revision.new`. False: it landed, but another writer
        wrote too (re-read the graph). Raises `WriteConflictError` when it did not land.
        """
        ...

    def time_limit(self, seconds: float) -> AbstractContextManager[None]:
        """Requests made by this thread inside the block give up after `seconds` where the store can."""
        ...

    def close(self) -> None: ...


def conditional_update(graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
                       beside: tuple[str, str] = ("", "")) -> str:
    """One DELETE/INSERT … WHERE that applies only if the graph's revision is still `revision.old`."""
    old = revision.facts(revision.old)
    return (f"DELETE {{ GRAPH <{graph}> {{ {old} {' '.join(deletes)} }} {beside[0]} }}\n"
            f"INSERT {{ GRAPH <{graph}> {{ {revision.facts([revision.new])} {' '.join(inserts)} }} {beside[1]} }}\n"
            f"WHERE {{ GRAPH <{graph}> {{ {old} }} }}")


def unconditional_update(graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
                         beside: tuple[str, str] = ("", "")) -> str:
    """The same write as `conditional_update` as one DELETE DATA / INSERT DATA (for a store with one writer)."""
    return (f"DELETE DATA {{ GRAPH <{graph}> {{ {revision.facts(revision.old)} {' '.join(deletes)} }} {beside[0]} }} ;\n"
            f"INSERT DATA {{ GRAPH <{graph}> {{ {revision.facts([revision.new])} {' '.join(inserts)} }} {beside[1]} }}")


def default_graph_is_union(sparql: str, union: bool, default_graph: list[str] | None, named_graphs: list[str] | None) -> bool:
    """Whether the default graph is the union of all graphs: asked for, and no dataset given or named in the query."""
    return union and default_graph is None and named_graphs is None and not has_dataset_clause(sparql)


def _graphs(iris: list[str] | None) -> Any:
    return None if iris is None else [ox.NamedNode(i) for i in iris]


# The bulk loader writes and ingests files of its own: a fixed cost (0.72 s against 0.42 s for a
# transactional load of 25k triples on disk, measured on a loaded 2-core VM) that only pays off on
# large loads (250k triples: 13.9 s against 34.9 s).
BULK_MIN_BYTES = 8 << 20


class EmbeddedStore:
    """pyoxigraph's RocksDB store on disk (`path`), or in memory when `path` is None."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self.snapshot_dir = self.path.parent / "snapshots" if self.path is not None else None
        try:
            if self.path is not None:
                self.path.mkdir(parents=True, exist_ok=True)
                self._store = ox.Store(str(self.path))
            else:
                self._store = ox.Store()
        except OSError as exc:
            raise StoreError(f"cannot open the store at {self.path}: {exc}") from exc
        # pyoxigraph serialises writers itself; the lock keeps read-modify-write sequences of the
        # world model (revision check, then update) from interleaving between threads.
        self.write_lock = threading.RLock()
        # The RocksDB directory is locked to this process, so every write goes through this object:
        # a counter of them tells a reader whether anything can have changed since it last looked.
        self.generation = 0

    def query(self, sparql: str, *, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None, union_default_graph: bool = False) -> QueryResult:
        try:
            return self._store.query(
                sparql,
                default_graph=_graphs(default_graph),
                named_graphs=_graphs(named_graphs),
                use_default_graph_as_union=default_graph_is_union(sparql, union_default_graph, default_graph, named_graphs),
            )
        except SyntaxError as exc:
            raise InvalidQueryError(f"malformed SPARQL query: {exc}") from exc
        except OSError as exc:
            raise StoreError(f"query failed: {exc}") from exc

    def update(self, sparql: str) -> None:
        self.generation += 1  # bumped even if the update fails: a reader re-validates, never trusts too much
        try:
            self._store.update(sparql)
        except SyntaxError as exc:
            raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
        except OSError as exc:
            raise StoreError(f"update failed: {exc}") from exc

    def load(self, data: bytes, fmt: ox.RdfFormat, graph: str, *, atomic: bool = True) -> None:
        """Add RDF to a graph; `atomic=False` takes pyoxigraph's bulk loader (2x faster on large data, not
        transactional) for data of `BULK_MIN_BYTES` or more."""
        self.generation += 1
        try:
            if atomic or len(data) < BULK_MIN_BYTES:
                self._store.load(data, format=fmt, to_graph=ox.NamedNode(graph))
            else:
                self._store.bulk_load(data, format=fmt, to_graph=ox.NamedNode(graph))
        except SyntaxError as exc:
            raise InvalidQueryError(f"malformed RDF: {exc}") from exc
        except OSError as exc:
            raise StoreError(f"load failed: {exc}") from exc

    def values(self, subject: str, predicate: str, graph: str) -> list[str]:
        return sorted(q.object.value for q in self._store.quads_for_pattern(
            ox.NamedNode(subject), ox.NamedNode(predicate), None, ox.NamedNode(graph)))

    def triples(self, graph: str) -> list[ox.Triple]:
        return [ox.Triple(q.subject, q.predicate, q.object)
                for q in self._store.quads_for_pattern(None, None, None, ox.NamedNode(graph))]

    def commit(self, graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
               beside: tuple[str, str] = ("", "")) -> bool:
        # Every write to the RocksDB directory goes through this object under `write_lock`, so the revision
        # is still `revision.old`: the guard of `conditional_update` would always match. Without it the
        # update has no WHERE to evaluate (a one-triple update on a 10k home: 0.10-0.12 against
        # 0.14-0.17 ms of CPU, /tmp script).
        self.update(unconditional_update(graph, revision, deletes, inserts, beside))
        return True

    def time_limit(self, seconds: float) -> AbstractContextManager[None]:
        return contextlib.nullcontext()  # pyoxigraph cannot interrupt a running query

    def close(self) -> None:
        self._store.flush()
        del self._store


class RemoteStore:
    """A SPARQL 1.1 Protocol server (e.g. `oxigraph serve`): query, update and Graph Store endpoints."""

    def __init__(self, url: str, *, query_path: str = "/query", update_path: str = "/update",
                 store_path: str = "/store", timeout_s: float = 30.0) -> None:
        base = url.rstrip("/")
        self.url = base
        self.query_url = base + query_path
        self.update_url = base + update_path
        self.store_url = base + store_path
        self._http = httpx.Client(timeout=timeout_s)
        self.write_lock = threading.RLock()
        self.generation = None  # other processes write to the server too
        self.path: Path | None = None
        self.snapshot_dir = None
        self._limits = threading.local()

    @contextlib.contextmanager
    def time_limit(self, seconds: float) -> Iterator[None]:
        before = getattr(self._limits, "timeout", None)
        self._limits.timeout = max(0.001, seconds)
        try:
            yield
        finally:
            self._limits.timeout = before

    def _post(self, url: str, **kwargs: object) -> httpx.Response:
        limit = getattr(self._limits, "timeout", None)
        try:
            if limit is None:
                resp = self._http.post(url, **kwargs)  # type: ignore[arg-type]
            else:
                resp = self._post_until(url, time.monotonic() + limit, **kwargs)
        except httpx.TimeoutException as exc:
            raise QueryTimeoutError(f"{url}: no answer within the time limit") from exc
        except httpx.HTTPError as exc:
            raise StoreError(f"{url}: {exc}") from exc
        if resp.status_code == 400:
            raise InvalidQueryError(f"the SPARQL server refused the request: {resp.text[:500]}")
        if resp.status_code >= 300:
            raise StoreError(f"{url}: HTTP {resp.status_code}: {resp.text[:500]}")
        return resp

    def _post_until(self, url: str, deadline: float, **kwargs: object) -> httpx.Response:
        """POST and read the whole answer before `deadline` (a streamed answer is cut off there too)."""
        kwargs["timeout"] = max(0.001, deadline - time.monotonic())
        with self._http.stream("POST", url, **kwargs) as resp:  # type: ignore[arg-type]
            chunks = []
            for chunk in resp.iter_bytes():
                if time.monotonic() > deadline:
                    raise QueryTimeoutError(f"{url}: the answer did not arrive within the time limit")
                chunks.append(chunk)
        headers = [(k, v) for k, v in resp.headers.multi_items() if k.lower() not in ("content-encoding", "content-length")]
        return httpx.Response(resp.status_code, headers=headers, content=b"".join(chunks), request=resp.request)

    def query(self, sparql: str, *, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None, union_default_graph: bool = False) -> QueryResult:
        params: list[tuple[str, str]] = [("default-graph-uri", g) for g in default_graph or []]
        params += [("named-graph-uri", g) for g in named_graphs or []]
        resp = self._send_query(sparql, params, default_graph_is_union(sparql, union_default_graph, default_graph,
                                                                       named_graphs))
        ctype = resp.headers.get("content-type", "")
        try:
            result = self._decode(resp.content, ctype, sparql)
        except SyntaxError as exc:
            # Oxigraph answers a timed-out query with HTTP 200 and a truncated body.
            raise QueryTimeoutError(f"truncated answer from the SPARQL server: {exc}") from exc
        if result is None:
            raise StoreError(f"unexpected answer type {ctype!r} from {self.query_url}")
        return result

    def _send_query(self, sparql: str, params: list[tuple[str, str]], union: bool) -> httpx.Response:
        if union:
            params = [*params, ("union-default-graph", "")]  # Oxigraph's extension of the protocol
        return self._post(self.query_url, params=params, content=sparql.encode(),
                          headers={"Content-Type": "application/sparql-query", "Accept": RESULT_TYPES})

    def _decode(self, content: bytes, content_type: str, sparql: str) -> QueryResult | None:
        return decode_results(content, content_type)

    def values(self, subject: str, predicate: str, graph: str) -> list[str]:
        rows = self.query(f"SELECT ?v WHERE {{ GRAPH <{graph}> {{ <{subject}> <{predicate}> ?v }} }}")
        return sorted(r["v"].value for r in rows)

    def update(self, sparql: str) -> None:
        self._post(self.update_url, content=sparql.encode(),
                   headers={"Content-Type": "application/sparql-update"})

    def load(self, data: bytes, fmt: ox.RdfFormat, graph: str, *, atomic: bool = True) -> None:
        self._post(self.store_url, params={"graph": graph}, content=data,
                   headers={"Content-Type": fmt.media_type})

    def triples(self, graph: str) -> list[ox.Triple]:
        return list(self.query(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}"))  # type: ignore[arg-type]

    def commit(self, graph: str, revision: Revision, deletes: Sequence[str], inserts: Sequence[str],
               beside: tuple[str, str] = ("", "")) -> bool:
        self.update(conditional_update(graph, revision, deletes, inserts, beside))
        # A server need not serialise conditional updates (oxigraph serve does not): check what
        # happened instead of assuming it.
        current = self.values(revision.subject, revision.predicate, graph)
        if current == [revision.new]:
            return True
        if revision.new in current or self._landed(graph, deletes, inserts):
            return False
        raise WriteConflictError(f"graph <{graph}> was changed by another writer meanwhile; nothing was written, retry")

    def _landed(self, graph: str, deletes: Sequence[str], inserts: Sequence[str]) -> bool:
        """Whether a write's inserted facts are all in the graph and its deleted ones all gone."""
        if inserts and not self.query(f"ASK {{ GRAPH <{graph}> {{ {' '.join(inserts)} }} }}"):
            return False
        return not any(self.query(f"ASK {{ GRAPH <{graph}> {{ {d} }} }}") for d in deletes)

    def close(self) -> None:
        self._http.close()


RESULT_TYPES = "application/sparql-results+json, application/n-triples;q=0.9"


def decode_results(content: bytes, content_type: str) -> QueryResult | None:
    """A SPARQL Protocol answer asked for with `RESULT_TYPES`, decoded by its media type (None: another type).

    Raises SyntaxError when the body is broken (e.g. truncated).
    """
    ctype = content_type.split(";")[0].strip()
    if ctype == "application/sparql-results+json":
        return ox.parse_query_results(content, format=ox.QueryResultsFormat.JSON)
    if ctype == "application/n-triples":
        return [ox.Triple(t.subject, t.predicate, t.object) for t in ox.parse(content, format=ox.RdfFormat.N_TRIPLES)]
    return None
