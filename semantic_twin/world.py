"""The world model: homes of objects kept in a triple store, with derived relations and planning queries."""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import pyoxigraph as ox

from . import codec, snapshot
from .codec import Fact, Room, Rooms, decode_home, home_iri, object_facts, object_iri, spec_to_object
from .errors import (DuplicateHomeError, DuplicateObjectError, InvalidQueryError, SceneError, StoreError, TwinError,
                     UnknownHomeError, UnknownObjectError)
from .objects import Pose, Relations, Size, TwinObject, check_id
from .ontology import H, RDF_TYPE, RDFS, Ontology
from .rdfsafe import parse_triples, rdf_format
from .events import Event, event_quads, events_graph, read_counter
from .robot_state import RobotState
from .history import thinnable
from .image import HomeState, Overlay, home_ntriples
from .live import LiveHome
from .live_world import DEFAULT_ROBOT_HISTORY_HZ, LiveTwin, RobotKit
from .relations import NEAR_M, Box, is_inside, relations_of, rests_on
from .store import EmbeddedStore, QueryResult, Store, open_store
from .thermal import thermal_check

_log = logging.getLogger(__name__)
PREFIXES = f"PREFIX : <{H}>\nPREFIX rdfs: <{RDFS}>\n"


Listener = Callable[[str, Mapping[str, TwinObject | None]], None]


class World(LiveTwin):
    """A store of homes, each a named graph of objects whose types, relations and thermal links stay derived.

    Every committed change appends one event (`events`, `subscribe`) in the same transaction; robots
    take state messages (`set_robot_state`); the past is read with `at` and `history`.
    """

    def __init__(self, store: Store, ontology: Ontology, *, robot_history_hz: float = DEFAULT_ROBOT_HISTORY_HZ) -> None:
        self.store = store
        self.ontology = ontology
        self.robot_history_hz = robot_history_hz
        self._homes: dict[str, HomeState] = {}
        self._live: dict[str, LiveHome] = {}
        self._kit = RobotKit()
        self._lock = threading.RLock()
        self._listeners: list[Listener] = []
        self._sync_ontology()

    def add_listener(self, listener: Listener) -> None:
        """Call `listener(home, changes)` after every committed write (changes: id → object, None if removed)."""
        self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        self._listeners.remove(listener)

    @classmethod
    def open(cls, data_dir: Path | None = None, *, store_url: str | None = None,
             ontology: Ontology | None = None, robot_history_hz: float = DEFAULT_ROBOT_HISTORY_HZ) -> World:
        """The world in the embedded store at `data_dir` (memory if None) or the remote store at `store_url`."""
        cache = Path(data_dir) / "cache" if data_dir is not None else None
        onto = ontology or Ontology.bundled(cache_dir=cache)
        return cls(open_store(Path(data_dir) / "store" if data_dir is not None else None, store_url), onto,
                   robot_history_hz=robot_history_hz)

    def close(self) -> None:
        """Write image snapshots of the cached homes (embedded store), then close the store."""
        for state in list(self._homes.values()):
            snapshot.save(self._snapshot_path(state.id), state, self.ontology.content_hash)
        self.store.close()

    def _snapshot_path(self, home: str) -> Path | None:
        path = getattr(self.store, "path", None)  # only the embedded store has one
        return None if path is None else Path(path).parent / "snapshots" / f"{home}.pickle"

    # --- ontology in the store -----------------------------------------------------------------
    def _sync_ontology(self) -> None:
        onto = self.ontology
        marker = f'<{codec.ONTOLOGY_GRAPH}> <{codec.TWIN}contentHash> "{onto.content_hash}"'
        if self.store.query(f"ASK {{ GRAPH <{codec.ONTOLOGY_GRAPH}> {{ {marker} }} }}"):
            return
        inferred = [
            f"<{H}{c}> <{RDFS}subClassOf> <{H}{a}> ."
            for c, ancestors in sorted(onto.ancestors.items()) for a in sorted(ancestors)
        ]
        with self.store.write_lock:
            self.store.update(f"DROP SILENT GRAPH <{codec.ONTOLOGY_GRAPH}> ; DROP SILENT GRAPH <{codec.INFERRED_GRAPH}>")
            self.store.load(ox.serialize(onto.triples, format=ox.RdfFormat.N_TRIPLES),
                            ox.RdfFormat.N_TRIPLES, codec.ONTOLOGY_GRAPH)
            self.store.load("\n".join(inferred).encode(), ox.RdfFormat.N_TRIPLES, codec.INFERRED_GRAPH)
            # Homes written under another ontology version must get their type closures re-derived.
            for home in self.homes():
                state = self._read_home(home)
                self._rewrite_all(state)
            self.store.update(f"INSERT DATA {{ GRAPH <{codec.ONTOLOGY_GRAPH}> {{ {marker} }} }}")

    # --- homes ---------------------------------------------------------------------------------
    def homes(self) -> list[str]:
        """Ids of every home in the store."""
        rows = self.store.query(
            f"SELECT ?g WHERE {{ GRAPH ?g {{ ?g a <{H}Home> ; <{codec.REVISION}> ?r }} }}")
        return sorted(r["g"].value[len(codec.HOME_NS):] for r in rows if r["g"].value.startswith(codec.HOME_NS))

    def create_home(self, home: str, *, label: str | None = None, rooms: Iterable[Room] = ()) -> None:
        """Create an empty home with its rooms."""
        check_id(home, "home id")
        rooms = Rooms({check_id(r.id, "room id"): r for r in rooms})
        self._write_new_home(home, label, rooms, {}, {})

    def load_scene(self, source: Path | bytes, *, home: str | None = None, fmt: ox.RdfFormat | None = None) -> str:
        """Load a scene file (one home) into a new home graph; return the home id."""
        if isinstance(source, bytes):
            data, name, fmt = source, "<scene>", fmt or ox.RdfFormat.TURTLE
        else:
            path = Path(source)
            try:
                data = path.read_bytes()
            except OSError as exc:
                raise SceneError(f"{path}: {exc}") from exc
            name, fmt = str(path), fmt or rdf_format(path)
        try:
            triples = [ox.Triple(t.subject, t.predicate, t.object) for t in parse_triples(data, fmt, name)]
        except SyntaxError as exc:
            raise SceneError(f"{name}: {exc}") from exc
        homes = {t.subject.value for t in triples if t.object == ox.NamedNode(H + "Home")}
        if home is None:
            if len(homes) != 1:
                raise SceneError(f"{name}: a scene describes exactly one :Home, found {len(homes)}")
            iri = homes.pop()
            if not iri.startswith(codec.HOME_NS):
                raise SceneError(f"{name}: home IRI <{iri}> is not under {codec.HOME_NS}")
            home = iri[len(codec.HOME_NS):]
        check_id(home, "home id")
        decoded = decode_home(home, triples, self.ontology, source=name)
        self._write_new_home(home, decoded.label, decoded.rooms, decoded.objects, decoded.extras)
        return home

    def load_bundled_scene(self, name: str = "paper_lab") -> str:
        """Load one of the scenes shipped with the package."""
        import importlib.resources

        path = importlib.resources.files("ontology") / "scenes" / f"{name}.ttl"
        if not path.is_file():
            raise SceneError(f"no bundled scene {name!r}")
        return self.load_scene(path.read_bytes(), fmt=ox.RdfFormat.TURTLE)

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
            self._live.pop(home, None)

    def _write_new_home(self, home: str, label: str | None, rooms: dict[str, Room],
                        objects: dict[str, TwinObject], extras: dict[str, frozenset[Fact]],
                        replace: bool = False) -> None:
        with self._lock, self.store.write_lock:
            if not replace and home in self.homes():
                raise DuplicateHomeError(f"home {home!r} already exists")
            rooms = rooms if isinstance(rooms, Rooms) else Rooms(rooms)
            rooms.locate(0.0, 0.0)  # build the room grid now (a many-room home), not on the first write
            state = HomeState(home, label, uuid.uuid4().hex, rooms, {}, dict(extras))
            for o in objects.values():
                state.index.put(o.id, Box(o.pose, o.size))
            state.objects = dict(objects)
            for oid in objects:
                state.objects[oid] = self._derive(state, state.objects[oid], thermal=False)
            self._derive_thermal_all(state)
            state.ids_of_type("HouseholdObject")  # build the type index now, not on the first write
            lines = home_ntriples(state)
            g = home_iri(home)
            # Leftovers of an interrupted load (no revision triple) are dropped first; the bulk
            # loader is safe here because the home only counts as present once its revision lands.
            self.store.update(f"DROP SILENT GRAPH <{g}>")
            self.store.load("\n".join(lines).encode(), ox.RdfFormat.N_TRIPLES, g, atomic=False)
            # The revision triple is written last: a home without one is an interrupted load. The creation
            # event (every object) goes in the same update, so a home never exists without its history.
            created = Event(1, time.time(), "create", dict(state.objects))
            _, ev_insert = event_quads(home, [created], None, (1, created.time), {}, {})
            self.store.update(f"DROP SILENT GRAPH <{events_graph(home)}> ;\n"
                              f'INSERT DATA {{ GRAPH <{g}> {{ <{g}> <{codec.REVISION}> "{state.revision}" }} {ev_insert} }}')
            self._homes[home] = state
            self._live[home] = LiveHome((1, created.time))

    # --- the cache -----------------------------------------------------------------------------
    def _revision(self, home: str) -> str | None:
        g = home_iri(home)
        revisions = self.store.values(g, codec.REVISION, g)
        return "|".join(revisions) if revisions else None

    def _home(self, home: str) -> HomeState:
        """The current image of a home, reloaded if another writer changed the store."""
        state = self._homes.get(home) if isinstance(home, str) else None
        generation = getattr(self.store, "generation", None)
        if state is not None and generation is not None and state.seen_generation == generation:
            return state  # embedded store, nothing written since the image was last validated
        try:
            check_id(home, "home id")
        except TwinError:
            raise UnknownHomeError(f"unknown home {home!r}") from None
        revision = self._revision(home)
        if revision is None:
            self._homes.pop(home, None)
            raise UnknownHomeError(f"unknown home {home!r}; homes: {', '.join(self.homes()) or 'none'}")
        state = self._homes.get(home)
        if state is None or state.revision != revision:
            with self._lock:
                cached = snapshot.load(self._snapshot_path(home), revision, self.ontology.content_hash) if state is None else None
                state = cached or self._read_home(home)
                self._homes[home] = state
        state.seen_generation = generation
        return state

    def _read_home(self, home: str) -> HomeState:
        g = home_iri(home)
        if isinstance(self.store, EmbeddedStore):
            triples = [ox.Triple(q.subject, q.predicate, q.object) for q in self.store.quads(g)]
        else:
            triples = list(self.store.query(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{g}> {{ ?s ?p ?o }} }}"))
        decoded = decode_home(home, triples, self.ontology, source=f"graph <{g}>")
        state = HomeState(home, decoded.label, decoded.revision or "", decoded.rooms, {}, decoded.extras)
        for o in decoded.objects.values():
            state.index.put(o.id, Box(o.pose, o.size))
        state.objects = dict(decoded.objects)
        for oid in decoded.objects:
            state.objects[oid] = self._derive(state, state.objects[oid], thermal=False)
        self._derive_thermal_all(state)
        state.ids_of_type("HouseholdObject")
        state.rooms.locate(0.0, 0.0)
        return state

    # --- derivation ----------------------------------------------------------------------------
    def _is_receptacle(self, state: HomeState) -> Any:
        return lambda oid: self.ontology.is_a(state.objects[oid].cls, "Receptacle") if oid in state.objects else False

    def _derive(self, state: HomeState, o: TwinObject, thermal: bool = True,
                agents: Mapping[str, set[str]] | None = None) -> TwinObject:
        box = state.index.box(o.id)
        rel = self._with_robots(state, o.id, box, relations_of(o.id, box, state.index, self._is_receptacle(state)))
        o = o.with_(relations=rel)
        if thermal:
            o = o.with_(heated_by=self._agents_for(state, o, "heat", agents),
                        cooled_by=self._agents_for(state, o, "cool", agents))
        return o

    def _with_robots(self, state: HomeState, oid: str, box: Box, rel: Relations) -> Relations:
        """Relations with `near` extended by the live robot parts (and, for a robot, what is near its parts)."""
        live = self._live.get(state.id)
        if live is None or not live.robots:
            return rel
        near = set(rel.near) | live.near_robots(box, exclude=oid)
        if oid in live.robots:
            near |= {n for ids in live.near_parts(oid, state.index).values() for n in ids if n in state.objects}
        return rel if near == set(rel.near) else Relations(rel.on_top_of, rel.inside, tuple(sorted(near)))

    def _agents_for(self, state: HomeState, patient: TwinObject, mode: str,
                    agents: Mapping[str, set[str]] | None = None) -> tuple[str, ...]:
        """Ids of the appliances that can heat (cool) `patient`, among `agents[mode]` (default: the type index)."""
        attr = "Heatable" if mode == "heat" else "Coolable"
        if not self.ontology.is_a(patient.cls, "CanBeHeated" if mode == "heat" else "CanBeCooled"):
            return ()
        ids = agents[mode] if agents is not None else state.ids_of_type(attr)
        found = []
        for aid in ids:
            a = state.objects.get(aid)
            if a is not None and thermal_check(self.ontology, patient, a, mode)[0]:  # type: ignore[arg-type]
                found.append(aid)
        return tuple(sorted(found))

    def _derive_thermal_all(self, state: HomeState) -> None:
        onto = self.ontology
        heaters = [a for a in state.objects.values() if onto.is_a(a.cls, "Heatable")]
        coolers = [a for a in state.objects.values() if onto.is_a(a.cls, "Coolable")]
        for oid, o in state.objects.items():
            hb = tuple(sorted(a.id for a in heaters if thermal_check(onto, o, a, "heat")[0])) \
                if onto.is_a(o.cls, "CanBeHeated") else ()
            cb = tuple(sorted(a.id for a in coolers if thermal_check(onto, o, a, "cool")[0])) \
                if onto.is_a(o.cls, "CanBeCooled") else ()
            if hb != o.heated_by or cb != o.cooled_by:
                state.objects[oid] = o.with_(heated_by=hb, cooled_by=cb)

    def _rewrite_all(self, state: HomeState) -> None:
        g = home_iri(state.id)
        for o in state.objects.values():
            o2 = o.with_(types=tuple(sorted(self.ontology.closure(o.cls))), affordances=tuple(self.ontology.affordances(o.cls)))
            state.objects[o.id] = o2
        state._by_type = None
        self._derive_thermal_all(state)
        lines = home_ntriples(state)
        lines.append(f'<{g}> <{codec.REVISION}> "{uuid.uuid4().hex}" .')
        self.store.update(f"DROP SILENT GRAPH <{g}>")
        self.store.load("\n".join(lines).encode(), ox.RdfFormat.N_TRIPLES, g)

    def _commit(self, state: HomeState, new: dict[str, TwinObject | None],
                new_extras: Mapping[str, frozenset[Fact]] | None = None, *, source: str = "python",
                robots: Mapping[str, RobotState] | None = None, sample: bool = True) -> None:
        """Write the changed objects and their event as one conditional transaction, then update the image."""
        g = home_iri(state.id)
        robots = dict(robots or {})
        live = self._live_home(state)
        if not isinstance(self.store, EmbeddedStore):
            live.counter = read_counter(self.store.values, state.id)  # another process may have written
        stored: list[Event] = []
        if live.counter is None:  # a home from before events: its first write records it whole first
            stored.append(Event(1, time.time(), "create", dict(state.objects)))
        seq, last_time = live.counter or (stored[0].seq, stored[0].time)
        t = max(last_time, *(r.time for r in robots.values())) if robots else max(last_time, time.time())
        event = Event(seq + 1, t, source, dict(new), robots)
        if source != "robot" or sample or not thinnable(event, {}):
            stored.append(event)
        else:
            event = Event(event.seq, t, source, event.objects, robots, stored=False)
        ev_delete, ev_insert = event_quads(state.id, stored, live.counter, (event.seq, t), robots,
                                           {rid: live.stored_robots[rid] for rid in robots if rid in live.stored_robots})
        new_extras = new_extras or {}
        deletes: list[str] = []
        inserts: list[str] = []
        for oid, obj in new.items():
            s = f"<{object_iri(state.id, oid)}>"
            old = state.objects.get(oid)
            extra_old = state.extras.get(oid, frozenset())
            extra_new = new_extras.get(oid, extra_old)
            before = object_facts(state.id, old, extra_old) if old is not None else frozenset()
            after = object_facts(state.id, obj, extra_new) if obj is not None else frozenset()
            deletes += [f"{s} {p} {v} ." for p, v in before - after]
            inserts += [f"{s} {p} {v} ." for p, v in after - before]
        revision = uuid.uuid4().hex
        rev_old = " ".join(f'<{g}> <{codec.REVISION}> "{r}" .' for r in state.revision.split("|"))
        rev_new = f'<{g}> <{codec.REVISION}> "{revision}" .'
        # One DELETE/INSERT … WHERE: it applies only if nobody else wrote since our image was read.
        self.store.update(
            f"DELETE {{ GRAPH <{g}> {{ {rev_old} {' '.join(deletes)} }} {ev_delete} }}\n"
            f"INSERT {{ GRAPH <{g}> {{ {rev_new} {' '.join(inserts)} }} {ev_insert} }}\n"
            f"WHERE {{ GRAPH <{g}> {{ {rev_old} }} }}"
        )
        if not isinstance(self.store, EmbeddedStore):
            # A remote server need not serialise conditional updates (oxigraph serve does not): check
            # what happened instead of assuming it.
            current = (self._revision(state.id) or "").split("|")
            if current != [revision]:
                self._homes.pop(state.id, None)  # reload on the next read, whatever happened
                if revision not in current and not self._landed(g, inserts, deletes):
                    raise StoreError(f"home {state.id!r} was changed by another writer meanwhile; "
                                     "nothing was written, retry")
        state.revision = revision
        state.seen_generation = getattr(self.store, "generation", None)
        for oid, obj in new.items():
            state.reindex(oid, state.objects.get(oid), obj)
            if obj is None:
                state.objects.pop(oid, None)
                state.extras.pop(oid, None)
            else:
                state.objects[oid] = obj
                if oid in new_extras:
                    state.extras[oid] = new_extras[oid]
        live.counter = (event.seq, t)
        live.stored_robots.update(robots)
        for rid in robots:
            if event.stored and rid in live.robots:
                live.robots[rid].last_sample = robots[rid].time
        for e in stored:
            live.hub.publish(e)
            if live.history is not None:
                live.history.add(e)
        if not event.stored:
            live.hub.publish(event)
        for listener in list(self._listeners):
            try:
                listener(state.id, new)
            except Exception:  # the write is committed; a failing observer must not make it look lost
                _log.exception("world listener %r failed", listener)

    def _landed(self, g: str, inserts: list[str], deletes: list[str]) -> bool:
        """Whether a write's inserted facts are all in the home graph and its deleted ones all gone."""
        if inserts and not self.store.query(f"ASK {{ GRAPH <{g}> {{ {' '.join(inserts)} }} }}"):
            return False
        return not any(self.store.query(f"ASK {{ GRAPH <{g}> {{ {d} }} }}") for d in deletes)

    # --- writes --------------------------------------------------------------------------------
    def add(self, home: str, *, id: str, cls: str, pose: Pose | Mapping[str, float], size: Size | Mapping[str, float],
            state: Mapping[str, Any] | None = None, mass_kg: float | None = None, material: str | None = None,
            room: str | None = None, label: str | None = None, source: str = "python") -> TwinObject:
        """Add one object; its types, relations and thermal links are derived (`source` names the path in its event)."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            spec = dict(id=id, cls=cls, pose=pose, size=size, state=state, mass_kg=mass_kg, material=material,
                        room=room, label=label)
            obj = spec_to_object(spec, self.ontology, st.rooms)
            if obj.id in st.objects or obj.id in st.rooms:
                raise DuplicateObjectError(f"object {obj.id!r} already exists in home {home!r}")
            return self._apply(st, {obj.id: obj}, source=source)[obj.id]  # type: ignore[return-value]

    def update(self, home: str, oid: str, *, pose: Pose | Mapping[str, float] | None = None,
               size: Size | Mapping[str, float] | None = None, state: Mapping[str, Any] | None = None,
               mass_kg: float | None = None, material: str | None = None, label: str | None = None,
               room: str | None = None, source: str = "python") -> TwinObject:
        """Change an object's pose, size, states (merged), mass, material, label or room."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            old = self._get(st, oid)
            merged = dict(old.state)
            merged.update(state or {})
            spec = dict(
                id=oid, cls=old.cls,
                pose=pose if pose is not None else old.pose,
                size=size if size is not None else old.size,
                state=merged, mass_kg=mass_kg if mass_kg is not None else old.mass_kg,
                material=material if material is not None else old.material,
                room=room if room is not None else (old.room if pose is None else None),
                label=label if label is not None else old.label,
            )
            obj = spec_to_object(spec, self.ontology, st.rooms)
            return self._apply(st, {oid: obj}, source=source)[oid]  # type: ignore[return-value]

    def move(self, home: str, oid: str, pose: Pose | Mapping[str, float], *, source: str = "python") -> TwinObject:
        """Set an object's pose; relations of what it touches are recomputed."""
        return self.update(home, oid, pose=pose, source=source)

    def remove(self, home: str, oid: str, *, source: str = "python") -> None:
        """Delete an object; relations that pointed at it are recomputed."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            self._get(st, oid)
            self._apply(st, {oid: None}, source=source)

    def _apply(self, st: HomeState, targets: dict[str, TwinObject | None],
               new_extras: Mapping[str, frozenset[Fact]] | None = None, *, source: str = "python",
               robots: Mapping[str, RobotState] | None = None, sample: bool = True) -> dict[str, TwinObject | None]:
        """Derive the consequences of changing some objects, commit them as one write, return the changes."""
        onto = self.ontology
        saved_boxes = {oid: (st.index.box(oid) if oid in st.objects else None) for oid in targets}
        objects_before = st.objects
        view = Overlay(objects_before)
        agents = {"heat": set(st.ids_of_type("Heatable")), "cool": set(st.ids_of_type("Coolable"))}
        touched: set[str] = set()
        thermal_agents_changed = False
        try:
            st.objects = view  # type: ignore[assignment]  # derive against the home with the change applied
            for oid, obj in targets.items():
                old = objects_before.get(oid)
                if old is not None:
                    touched |= st.index.around(st.index.box(oid))
                if obj is None:
                    st.index.remove(oid)
                    view.pop(oid, None)
                else:
                    box = Box(obj.pose, obj.size)
                    st.index.put(oid, box)
                    touched |= st.index.around(box)
                    view[oid] = obj
                for mode, attr in (("heat", "Heatable"), ("cool", "Coolable")):
                    if obj is not None and onto.is_a(obj.cls, attr):
                        agents[mode].add(oid)
                    else:
                        agents[mode].discard(oid)
                for o in (old, obj):
                    if o is not None and (onto.is_a(o.cls, "Heatable") or onto.is_a(o.cls, "Coolable")):
                        if old is None or obj is None or old.size != obj.size or old.cls != obj.cls:
                            thermal_agents_changed = True
            changes: dict[str, TwinObject | None] = {oid: None for oid, o in targets.items() if o is None}
            for oid, obj in targets.items():
                if obj is not None:
                    old = objects_before.get(oid)
                    same_thermal = old is not None and (old.cls, old.size, old.material) == (obj.cls, obj.size, obj.material)
                    obj = self._derive(st, obj, thermal=not same_thermal, agents=agents)
                    if same_thermal:
                        obj = obj.with_(heated_by=old.heated_by, cooled_by=old.cooled_by)  # type: ignore[union-attr]
                    view[oid] = changes[oid] = obj
            for other in touched - set(targets):
                o = view[other]
                rel = self._neighbour_relations(st, o, targets)
                if rel != o.relations:
                    view[other] = changes[other] = o.with_(relations=rel)
            if thermal_agents_changed:
                for other, o in view.items():
                    hb = self._agents_for(st, o, "heat", agents)
                    cb = self._agents_for(st, o, "cool", agents)
                    if hb != o.heated_by or cb != o.cooled_by:
                        view[other] = changes[other] = o.with_(heated_by=hb, cooled_by=cb)
        except BaseException:
            st.objects = objects_before
            self._restore_index(st, saved_boxes)
            raise
        st.objects = objects_before
        try:
            self._commit(st, changes, new_extras, source=source, robots=robots, sample=sample)
        except BaseException:
            self._restore_index(st, saved_boxes)  # the store refused the write: nothing changed
            raise
        return changes

    def _neighbour_relations(self, st: HomeState, o: TwinObject, targets: Mapping[str, TwinObject | None]) -> Relations:
        """Relations of an object near the changed ones: recomputed fully only if its support or container may change."""
        box = st.index.box(o.id)
        rel = o.relations
        for oid in targets:
            if oid in (rel.on_top_of, rel.inside):
                break
            if oid in st.objects and (rests_on(box, st.index.box(oid)) or is_inside(box, st.index.box(oid))):
                break
        else:
            # Only nearness to the changed objects can differ: adjust the near list for them alone.
            near = set(rel.near) - set(targets)
            for oid in targets:
                if oid in st.objects:
                    other = st.index.box(oid)
                    related = is_inside(other, box) or rests_on(other, box)
                    if not related and box.gap(other) <= NEAR_M:
                        near.add(oid)
            return self._with_robots(st, o.id, box, Relations(rel.on_top_of, rel.inside, tuple(sorted(near))))
        return self._with_robots(st, o.id, box, relations_of(o.id, box, st.index, self._is_receptacle(st)))

    @staticmethod
    def _restore_index(st: HomeState, saved: dict[str, Box | None]) -> None:
        for oid, box in saved.items():
            if box is None:
                st.index.remove(oid)
            else:
                st.index.put(oid, box)

    def apply_changes(self, home: str, objects: Mapping[str, TwinObject | None], *,
                      source: str = "python") -> dict[str, TwinObject | None]:
        """Set whole objects (None removes one) in one write, re-deriving what depends on them."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            targets: dict[str, TwinObject | None] = {}
            for oid, o in objects.items():
                if o is None:
                    self._get(st, oid)
                    targets[oid] = None
                else:
                    spec = dict(id=oid, cls=o.cls, pose=o.pose, size=o.size, state=o.state, mass_kg=o.mass_kg,
                                material=o.material, room=o.room, label=o.label)
                    targets[oid] = spec_to_object(spec, self.ontology, st.rooms)
            return self._apply(st, targets, source=source) if targets else {}

    def fork(self, home: str) -> World:
        """An in-memory copy of one home (same ontology) to try changes on without touching this world."""
        st = self._home(home)
        copy = World(EmbeddedStore(None), self.ontology)
        copy._write_new_home(home, st.label, dict(st.rooms), dict(st.objects), dict(st.extras))
        return copy

    # --- reads ---------------------------------------------------------------------------------
    def _get(self, st: HomeState, oid: str) -> TwinObject:
        try:
            return st.objects[oid]
        except (KeyError, TypeError):
            raise UnknownObjectError(f"unknown object {oid!r} in home {st.id!r}") from None

    def get(self, home: str, oid: str) -> TwinObject:
        """One object by id."""
        return self._get(self._home(home), oid)

    def rooms(self, home: str) -> list[Room]:
        """The rooms of a home."""
        return list(self._home(home).rooms.values())

    def home_label(self, home: str) -> str | None:
        return self._home(home).label

    def objects(self, home: str, *, affordance: str | None = None, cls: str | None = None,
                room: str | None = None, state: Mapping[str, Any] | None = None, inside: str | None = None,
                on_top_of: str | None = None, near: str | None = None,
                limit: int | None = None, offset: int = 0) -> list[TwinObject]:
        """Objects matching every given filter (class filters include subclasses), ordered by id."""
        st = self._home(home)
        onto = self.ontology
        if affordance is not None:
            onto.check_class(affordance)
        if cls is not None:
            onto.check_class(cls)
        checks = dict(state or {})
        for name in checks:
            if name not in onto.state_domains:
                raise codec.InvalidStateError(f"unknown state {name!r}")
        for ref in (inside, on_top_of, near):
            if ref is not None:
                self._get(st, ref)
        if room is not None and room not in st.rooms:
            raise UnknownObjectError(f"unknown room {room!r} in home {home!r}")
        candidates: Iterable[str] = st.objects
        if affordance is not None:
            candidates = st.ids_of_type(affordance)
        if cls is not None:
            candidates = st.ids_of_type(cls) & set(candidates)
        out = []
        for oid in sorted(candidates):
            o = st.objects[oid]
            if room is not None and o.room != room:
                continue
            if inside is not None and o.relations.inside != inside:
                continue
            if on_top_of is not None and o.relations.on_top_of != on_top_of:
                continue
            if near is not None and near not in o.relations.near:
                continue
            if any(o.state.get(k) != v for k, v in checks.items()):
                continue
            out.append(o)
        return out[offset: None if limit is None else offset + limit]

    # --- planning questions --------------------------------------------------------------------
    def heaters_for(self, home: str, oid: str) -> list[TwinObject]:
        """Appliances that can heat the object."""
        st = self._home(home)
        return [st.objects[a] for a in self._get(st, oid).heated_by]

    def coolers_for(self, home: str, oid: str) -> list[TwinObject]:
        """Appliances that can cool the object."""
        st = self._home(home)
        return [st.objects[a] for a in self._get(st, oid).cooled_by]

    def heatable(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Every object that some appliance can heat, with those appliances."""
        return self._thermal_pairs(self._home(home), "CanBeHeated", "heated_by")

    def coolable(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Every object that some appliance can cool, with those appliances."""
        return self._thermal_pairs(self._home(home), "CanBeCooled", "cooled_by")

    @staticmethod
    def _thermal_pairs(st: HomeState, patient_class: str, field: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        out = []
        for oid in sorted(st.ids_of_type(patient_class)):
            o = st.objects[oid]
            agents = getattr(o, field)
            if agents:
                out.append((o, [st.objects[a] for a in agents]))
        return out

    def why_not_heat(self, home: str, oid: str, appliance: str, mode: str = "heat") -> tuple[bool, str]:
        """Whether the appliance can heat (or cool) the object, with the rule that decides it."""
        st = self._home(home)
        return thermal_check(self.ontology, self._get(st, oid), self._get(st, appliance), mode)  # type: ignore[arg-type]

    def contents(self, home: str, oid: str) -> list[TwinObject]:
        """Objects inside a receptacle."""
        st = self._home(home)
        self._get(st, oid)
        return [o for _, o in sorted(st.objects.items()) if o.relations.inside == oid]

    def closed_receptacles(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Openable receptacles that are closed, with what is inside each."""
        st = self._home(home)
        closed = sorted(oid for oid in st.ids_of_type("Openable") & st.ids_of_type("Receptacle")
                        if st.objects[oid].state.get("isOpen") is False)
        inside: dict[str, list[TwinObject]] = {oid: [] for oid in closed}
        for o in st.objects.values():
            if o.relations.inside in inside:
                inside[o.relations.inside].append(o)
        return [(st.objects[oid], sorted(inside[oid], key=lambda o: o.id)) for oid in closed]

    def closed_openables(self, home: str) -> list[TwinObject]:
        """Openable objects that are closed."""
        return self.objects(home, affordance="Openable", state={"isOpen": False})

    # --- SPARQL --------------------------------------------------------------------------------
    def query(self, sparql: str, *, home: str | None = None, default_graph: list[str] | None = None,
              named_graphs: list[str] | None = None) -> QueryResult:
        """Run a SPARQL SELECT/ASK/CONSTRUCT/DESCRIBE; by default over the union of all graphs.

        With `home`, the default graph is that home plus the ontology (asserted and inferred).
        """
        if home is not None:
            self._home(home)
            default_graph = [home_iri(home), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH]
        return self.store.query(PREFIXES + sparql if "PREFIX :" not in sparql else sparql,
                                default_graph=default_graph, named_graphs=named_graphs,
                                union_default_graph=default_graph is None)

    def _drop_replaced_closures(self, st: HomeState, before: set[ox.Triple], after: list[ox.Triple]) -> list[ox.Triple]:
        """Where an update deleted an object's class, drop the rest of that class's closure too."""
        rdf_type = ox.NamedNode(RDF_TYPE)
        types_before: dict[str, set[str]] = {}
        for t in before:
            if t.predicate == rdf_type:
                types_before.setdefault(t.subject.value, set()).add(t.object.value)
        types_after: dict[str, set[str]] = {}
        for t in after:
            if t.predicate == rdf_type:
                types_after.setdefault(t.subject.value, set()).add(t.object.value)
        drop: set[tuple[str, str]] = set()
        for oid, o in st.objects.items():
            s = object_iri(st.id, oid)
            now = types_after.get(s, set())
            if H + o.cls not in now and now:
                added = now - types_before.get(s, set())
                drop |= {(s, H + a) for a in self.ontology.closure(o.cls) if H + a not in added}
        return [t for t in after if not (t.predicate == rdf_type and (t.subject.value, t.object.value) in drop)]

    def sparql_update(self, sparql: str, *, home: str) -> list[str]:
        """Apply a SPARQL update confined to one home graph, re-deriving what it changed; return changed ids.

        The update runs first on a scratch copy of the home (and a read-only copy of the ontology);
        if it touches any other graph it is refused. The difference is then validated as objects and
        written back as one transaction with type closures, relations and thermal links re-derived.
        """
        with self._lock, self.store.write_lock:
            st = self._home(home)
            g = home_iri(home)
            scratch = ox.Store()
            lines = home_ntriples(st)
            lines.append(f'<{g}> <{codec.REVISION}> "{st.revision}" .')
            home_nt = "\n".join(lines).encode()
            # The home is both the default graph and <g>, so plain, WITH and GRAPH forms all address it;
            # the ontology sits beside it in the default graph for WHERE clauses, read-only.
            default = ox.DefaultGraph()
            scratch.load(home_nt, format=ox.RdfFormat.N_TRIPLES, to_graph=default)
            scratch.update(f"COPY DEFAULT TO <{g}>")  # inside the store: no second parse of the home
            scratch.extend(ox.Quad(t.subject, t.predicate, t.object, default) for t in self.ontology.triples)
            onto_sig = _signature(self.ontology.triples)
            # Read back through the store, which canonicalises literals ("0.0"^^xsd:double is "0").
            before = {ox.Triple(q.subject, q.predicate, q.object)
                      for q in scratch.quads_for_pattern(None, None, None, ox.NamedNode(g))}
            try:
                scratch.update(PREFIXES + sparql if "PREFIX :" not in sparql else sparql)
            except SyntaxError as exc:
                raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
            except OSError as exc:
                raise InvalidQueryError(f"SPARQL update failed: {exc}") from exc
            graphs = {q.graph_name for q in scratch}
            allowed = {ox.NamedNode(g), default}
            if not graphs <= allowed:
                other = sorted(str(x) for x in graphs - allowed)
                raise InvalidQueryError(f"updates are confined to the home graph <{g}>; this one writes {', '.join(other)}")
            home_prefix = object_iri(home, "")
            default_after, rest = set(), []
            for q in scratch.quads_for_pattern(None, None, None, default):
                t = ox.Triple(q.subject, q.predicate, q.object)
                if isinstance(t.subject, ox.NamedNode) and (t.subject.value.startswith(home_prefix) or t.subject.value == g):
                    default_after.add(t)
                else:
                    rest.append(t)
            if _signature(rest) != onto_sig:
                raise InvalidQueryError(f"updates may only write subjects of the home (<{home_prefix}…>), not the ontology or other IRIs")
            named_after = {ox.Triple(q.subject, q.predicate, q.object)
                           for q in scratch.quads_for_pattern(None, None, None, ox.NamedNode(g))}
            # Changes made through either address of the home count; the union of both edits wins.
            after_default = default_after
            after = ((before - (before - after_default) - (before - named_after))
                     | (after_default - before) | (named_after - before))
            touched = {t.subject.value for t in after ^ before}
            fixed = {g} | {object_iri(home, r) for r in st.rooms}
            if touched & fixed:
                raise InvalidQueryError("updates may change objects, not the home's label or rooms")
            # Only the subjects the update touched are decoded and validated again.
            subset = [t for t in after if t.subject.value in touched]
            subset = self._drop_replaced_closures(st, {t for t in before if t.subject.value in touched}, subset)
            by_subject: dict[str, list[ox.Triple]] = {}
            for t in subset:
                by_subject.setdefault(t.subject.value, []).append(t)
            changed: dict[str, TwinObject | None] = {}
            extras: dict[str, frozenset[Fact]] = {}
            prefix = object_iri(home, "")
            for subject in sorted(touched):
                if not subject.startswith(prefix):
                    raise InvalidQueryError(f"updates may only write subjects of the home (<{prefix}…>), not <{subject}>")
                oid = subject[len(prefix):]
                ts = by_subject.get(subject, [])
                if not ts:
                    if oid in st.objects:
                        changed[oid] = None
                    continue
                try:
                    o, extra = codec.decode_object(home, oid, ts, self.ontology, st.rooms)
                except TwinError as exc:
                    raise type(exc)(f"the updated home: object {oid!r}: {exc}") from exc
                old = st.objects.get(oid)
                if old is None or _core(old) != _core(o) or st.extras.get(oid, frozenset()) != extra:
                    changed[oid] = o
                    extras[oid] = extra
            if changed:
                self._apply(st, changed, extras, source="sparql")
            return sorted(changed)


def _signature(triples: Iterable[ox.Triple]) -> tuple[frozenset[ox.Triple], int]:
    """Ground triples plus the count of blank-node triples (blank ids change across stores)."""
    ground, blank = set(), 0
    for t in triples:
        if isinstance(t.subject, ox.BlankNode) or isinstance(t.object, ox.BlankNode):
            blank += 1
        else:
            ground.add(t)
    return frozenset(ground), blank


def _core(o: TwinObject) -> tuple[Any, ...]:
    return (o.cls, o.pose, o.size, o.state, o.mass_kg, o.material, o.room, o.label)
