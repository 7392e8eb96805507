"""A query worker's in-memory copies of the homes it answers for (see semantic_twin.home_copy).

A copy is built on a thread of the worker the first time a home-scoped query misses it, while that
query and the next ones are answered from the on-disk store; then the server sends with each query
the writes the copy has not seen (semantic_twin.world.change_log), so it stays at the home's revision
in O(change). The copies of one worker hold at most `budget_triples` triples, least recently used
dropped first; a larger home is never copied and is always answered from the store. A build waits
as long after the last one as that one took, so that queries cycling through more homes than fit
keep at most half of a worker's time on copying.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from typing import Any

import pyoxigraph as ox

from semantic_twin.codec import home_iri
from semantic_twin.home_copy import HomeCopy

# ~350 bytes of worker memory per copied triple (a 10k-object home: 255k triples, ~90 MB), so that a
# worker stays well under the server's 512 MB limit (api.query_runner.MAX_WORKER_RSS).
BUDGET_TRIPLES = 600_000
RETRY_S = 60.0  # a home found too large is measured again after this long


class WorkerCopies:
    """The copies of one worker process, and the one build at a time that makes them."""

    def __init__(self, budget_triples: int = BUDGET_TRIPLES) -> None:
        self.budget_triples = budget_triples
        self._ready: OrderedDict[str, tuple[HomeCopy, int]] = OrderedDict()  # home → (copy, triples), LRU order
        self._building: str | None = None
        self._too_large: dict[str, float] = {}  # home → when it was measured
        self._next_build = 0.0  # monotonic time before which no build starts
        self._lock = threading.Lock()

    def usable(self, source: ox.Store, spec: dict[str, Any]) -> HomeCopy | None:
        """The copy of spec's home brought to spec's revision, or None (then a build may start).

        `spec`: home, revision (the server's), since (the copy's revision as the server last heard
        it) and deltas (the writes from since to revision, None if the server no longer keeps them).
        """
        home, want = spec["home"], spec["revision"]
        with self._lock:
            entry = self._ready.get(home)
            if entry is not None:
                self._ready.move_to_end(home)
        copy = entry[0] if entry is not None else None
        if copy is not None and copy.revision != want and spec["since"] == copy.revision:
            try:
                if spec["deltas"] is None:
                    raise LookupError("the writes since this copy are no longer kept")
                for old, new, deletes, inserts in spec["deltas"]:
                    if old != copy.revision:
                        raise LookupError("the writes sent do not follow this copy's revision")
                    copy.apply(old, new, deletes, inserts)
            except (LookupError, OSError, RuntimeError, SyntaxError, ValueError):
                self._drop(home)
                copy = None
        if copy is None:
            self._build_soon(source, home)
            return None
        return copy if copy.revision == want else None

    def revision(self, home: str) -> str | None:
        """The revision of this worker's copy of a home (None: no copy yet)."""
        with self._lock:
            entry = self._ready.get(home)
        return entry[0].revision if entry is not None else None

    def _drop(self, home: str) -> None:
        with self._lock:
            self._ready.pop(home, None)

    def _build_soon(self, source: ox.Store, home: str) -> None:
        with self._lock:
            now = time.monotonic()
            if self._building is not None or now < self._next_build or \
                    now - self._too_large.get(home, -RETRY_S) < RETRY_S:
                return
            self._building = home
        threading.Thread(target=self._build, args=(source, home), name=f"copy-{home}", daemon=True).start()

    def _build(self, source: ox.Store, home: str) -> None:
        started = time.monotonic()
        try:
            rows = source.query(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{home_iri(home)}> {{ ?s ?p ?o }} }}")
            triples = int(next(iter(rows))[0].value)  # type: ignore[arg-type, index, union-attr]
            if triples > self.budget_triples:
                with self._lock:
                    self._too_large[home] = time.monotonic()
                return
            copy = HomeCopy.from_store(source, home)
            if copy is None:  # the home is gone, or was mid-load in this snapshot
                return
            with self._lock:
                self._too_large.pop(home, None)
                self._ready[home] = (copy, triples)
                while sum(n for _, n in self._ready.values()) > self.budget_triples and len(self._ready) > 1:
                    self._ready.popitem(last=False)
        except (OSError, RuntimeError, SyntaxError, ValueError, StopIteration):
            pass  # the queries keep going to the store; the next miss tries again
        finally:
            with self._lock:
                self._building = None
                now = time.monotonic()
                self._next_build = now + (now - started)


__all__ = ["BUDGET_TRIPLES", "WorkerCopies"]
