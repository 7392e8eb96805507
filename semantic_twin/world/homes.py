"""The homes of a world: listing, creating, loading scenes into, bulk-filling and dropping them."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pyoxigraph as ox

from .. import codec
from ..codec import Fact, Room, Rooms, decode_home, home_iri, spec_to_object
from ..errors import DuplicateHomeError, DuplicateObjectError, TwinError
from ..events import Event, event_quads, events_graph
from ..home_copy import HomeCopy
from ..live import LiveHome
from ..objects import TwinObject, check_id
from ..ontology import H, Ontology
from ..store import Store
from .derivation import derive_all
from .image import HomeState, home_ntriples
from .change_log import ChangeLog
from .scene import bundled_scene, read_scene


class HomeCatalog:
    """The part of `World` that makes and removes whole homes (each a named graph with its event log)."""

    store: Store
    ontology: Ontology
    _lock: threading.RLock
    _homes: dict[str, HomeState]
    _live: dict[str, LiveHome]
    _query_image: HomeCopy | None
    changes: ChangeLog
    _home: Callable[[str], HomeState]

    def homes(self) -> list[str]:
        """Ids of every home in the store."""
        rows = self.store.query(f"SELECT ?g WHERE {{ GRAPH ?g {{ ?g a <{H}Home> ; <{codec.REVISION}> ?r }} }}")
        return sorted(r["g"].value[len(codec.HOME_NS):] for r in rows if r["g"].value.startswith(codec.HOME_NS))

    def create_home(self, home: str, *, label: str | None = None, rooms: Iterable[Room] = ()) -> None:
        """Create an empty home with its rooms."""
        check_id(home, "home id")
        self._write_new_home(home, label, Rooms({check_id(r.id, "room id"): r for r in rooms}), {}, {})

    def load_scene(self, source: Path | bytes, *, home: str | None = None, fmt: ox.RdfFormat | None = None) -> str:
        """Load a scene file (one home) into a new home graph; return the home id."""
        home, triples, name = read_scene(source, home, fmt)
        decoded = decode_home(home, triples, self.ontology, source=name)
        self._write_new_home(home, decoded.label, decoded.rooms, decoded.objects, decoded.extras)
        return home

    def load_bundled_scene(self, name: str = "paper_lab") -> str:
        """Load one of the scenes shipped with the package."""
        return self.load_scene(bundled_scene(name), fmt=ox.RdfFormat.TURTLE)

    def add_many(self, home: str, specs: Iterable[Mapping[str, Any]]) -> int:
        """Add many objects to an empty home in one load (bulk import); return how many."""
        state = self._home(home)
        objects = {}
        for spec in specs:
            o = spec_to_object(dict(spec), self.ontology, state.rooms)
            if o.id in objects or o.id in state.objects:
                raise DuplicateObjectError(f"object {o.id!r} already exists in home {home!r}")
            objects[o.id] = o
        with self._lock, self.store.write_lock:
            if state.objects:
                raise TwinError("add_many loads into an empty home; use add() for a populated one")
            self._write_new_home(home, state.label, state.rooms, objects, {}, replace=True)
        return len(objects)

    def drop_home(self, home: str) -> None:
        """Delete a home and everything in it."""
        with self._lock, self.store.write_lock:
            self._home(home)
            self.store.update(f"DROP GRAPH <{home_iri(home)}> ; DROP SILENT GRAPH <{events_graph(home)}>")
            self._homes.pop(home, None)
            self.changes.forget(home)
            if self._query_image is not None and self._query_image.home == home:
                self._query_image = None
            self._live.pop(home, None)

    def _write_new_home(self, home: str, label: str | None, rooms: dict[str, Room],
                        objects: dict[str, TwinObject], extras: dict[str, frozenset[Fact]],
                        replace: bool = False) -> None:
        with self._lock, self.store.write_lock:
            if not replace and home in self.homes():
                raise DuplicateHomeError(f"home {home!r} already exists")
            state = HomeState(home, label, uuid.uuid4().hex, rooms if isinstance(rooms, Rooms) else Rooms(rooms),
                              {}, dict(extras))
            derive_all(self.ontology, state, objects)
            g = home_iri(home)
            # Leftovers of an interrupted load (no revision triple) are dropped first; the bulk
            # loader is safe here because the home only counts as present once its revision lands.
            self.store.update(f"DROP SILENT GRAPH <{g}>")
            data = "\n".join(home_ntriples(state)).encode()
            created = Event(1, time.time(), "create", dict(state.objects))
            # The store's load runs without the GIL: the creation event's JSON of every object is built
            # meanwhile on this thread (at 30k objects 2.4 s of a 14.6 s load were that JSON).
            with ThreadPoolExecutor(1, thread_name_prefix="home-load") as pool:
                loading = pool.submit(self.store.load, data, ox.RdfFormat.N_TRIPLES, g, atomic=False)
                try:
                    _, ev_insert = event_quads(home, [created], None, (1, created.time), {}, {})
                finally:
                    loading.result()
            # The revision triple is written last: a home without one is an interrupted load. The creation
            # event (every object) goes in the same update, so a home never exists without its history.
            self.store.update(f"DROP SILENT GRAPH <{events_graph(home)}> ;\n"
                              f'INSERT DATA {{ GRAPH <{g}> {{ <{g}> <{codec.REVISION}> "{state.revision}" }} {ev_insert} }}')
            self._homes[home] = state
            self.changes.forget(home)
            self._live[home] = LiveHome((1, created.time))


__all__ = ["HomeCatalog"]
