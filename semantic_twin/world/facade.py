"""The World: homes of objects kept in a triple store, their derived relations, writes and planning questions."""

from __future__ import annotations

import logging
import threading
import uuid
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any


from .. import codec
from ..codec import Fact, Room, decode_home, home_iri, spec_to_object
from ..errors import DuplicateObjectError, TwinError, UnknownHomeError, WriteConflictError
from ..events import event_quads, read_counter
from ..home_copy import HomeCopy
from ..live import LiveHome
from ..live_world import DEFAULT_ROBOT_HISTORY_HZ, LiveTwin, RobotKit
from ..objects import Pose, Size, TwinObject, check_id
from ..ontology import Ontology
from ..robot_state import RobotState
from ..store import EmbeddedStore, Revision, Store
from ..store_url import open_store
from ..thermal import thermal_check
from . import questions, snapshot
from .change_log import ChangeLog, Delta
from .derivation import derive_all, derive_changes, restore_index
from .homes import HomeCatalog
from .sparql_access import SparqlAccess
from .image import HomeState, apply_to_image, fact_diff
from .ontology_graphs import sync_ontology

_log = logging.getLogger(__name__)

Listener = Callable[[str, Mapping[str, TwinObject | None]], None]


class World(HomeCatalog, SparqlAccess, LiveTwin):
    """A store of homes, each a named graph of objects whose types, relations and thermal links stay derived.

    Every committed change appends one event (`events`, `subscribe`) in the same transaction; robots
    take state messages (`set_robot_state`); the past is read with `at` and `history`.
    """

    def __init__(self, store: Store, ontology: Ontology, *,
                 robot_history_hz: float = DEFAULT_ROBOT_HISTORY_HZ) -> None:
        self.store = store
        self.ontology = ontology
        self.robot_history_hz = robot_history_hz
        self._homes: dict[str, HomeState] = {}
        self._live: dict[str, LiveHome] = {}
        self._kit = RobotKit()
        self._lock = threading.RLock()
        self._listeners: list[Listener] = []
        # In-memory copies for home-scoped queries (see query_image), kept only for the embedded store,
        # which only this world writes; one home at a time, the one queried last.
        self._query_image: HomeCopy | None = None
        # The embedded store's recent deltas per home, for the query workers' copies (see change_log).
        self.changes = ChangeLog()
        sync_ontology(self.store, self.ontology, self.homes, self._read_home)

    def add_listener(self, listener: Listener) -> None:
        """Call `listener(home, changes)` after every committed write (changes: id → object, None if removed)."""
        self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        """Stop calling a listener added with `add_listener`."""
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
        """Write image snapshots of the cached homes (where the store keeps them), then close the store."""
        for state in list(self._homes.values()):
            snapshot.save(snapshot.path_of(self.store.snapshot_dir, state.id), state, self.ontology.content_hash)
        self.store.close()

    # --- the image cache -----------------------------------------------------------------------
    def _home(self, home: str) -> HomeState:
        """The current image of a home, reloaded if another writer changed the store."""
        state = self._homes.get(home) if isinstance(home, str) else None
        generation = self.store.generation
        if state is not None and generation is not None and state.seen_generation == generation:
            return state  # nothing written through this store since the image was last validated
        try:
            check_id(home, "home id")
        except TwinError:
            raise UnknownHomeError(f"unknown home {home!r}") from None
        g = home_iri(home)
        revision = "|".join(self.store.values(g, codec.REVISION, g)) or None
        if revision is None:
            self._homes.pop(home, None)
            raise UnknownHomeError(f"unknown home {home!r}; homes: {', '.join(self.homes()) or 'none'}")
        state = self._homes.get(home)
        if state is None or state.revision != revision:
            with self._lock:
                path = snapshot.path_of(self.store.snapshot_dir, home)
                cached = snapshot.load(path, revision, self.ontology.content_hash) if state is None else None
                state = cached or self._read_home(home)
                self._homes[home] = state
        state.seen_generation = generation
        return state

    def _read_home(self, home: str) -> HomeState:
        g = home_iri(home)
        decoded = decode_home(home, self.store.triples(g), self.ontology, source=f"graph <{g}>")
        state = HomeState(home, decoded.label, decoded.revision or "", decoded.rooms, {}, decoded.extras)
        derive_all(self.ontology, state, decoded.objects)
        return state

    # --- writes --------------------------------------------------------------------------------
    def _apply(self, st: HomeState, targets: Mapping[str, TwinObject | None],
               new_extras: Mapping[str, frozenset[Fact]] | None = None, *, source: str = "python",
               robots: Mapping[str, RobotState] | None = None, sample: bool = True) -> dict[str, TwinObject | None]:
        """Derive the consequences of changing some objects, commit them with their event as one write.

        `source` names the write's path in its event; `robots` are robot states set by it; `sample`
        False makes a robot-only event live-only (streamed, not stored in the history).
        """
        changes, undo = derive_changes(self.ontology, st, targets)
        new_extras = new_extras or {}
        deletes, inserts = fact_diff(st, changes, new_extras)
        g = home_iri(st.id)
        revision = Revision(g, codec.REVISION, tuple(st.revision.split("|")), uuid.uuid4().hex)
        robots = dict(robots or {})
        live = self._live_home(st)
        if self.store.generation is None:
            live.counter = live.mark = read_counter(self.store.values, st.id)  # another process may have written
        stored, event = live.next_events(st.objects, source, changes, robots, sample)
        mark = live.mark_for(event)
        beside = event_quads(st.id, stored, live.mark, mark, robots,
                             {rid: live.stored_robots[rid] for rid in robots if rid in live.stored_robots})
        try:
            current = self.store.commit(g, revision, deletes, inserts, beside)
        except BaseException as exc:
            restore_index(st, undo)  # the store refused the write: nothing changed
            if isinstance(exc, WriteConflictError):
                self._homes.pop(st.id, None)
            raise
        if not current:
            self._homes.pop(st.id, None)  # landed beside another writer's change: reload on the next read
        elif self.store.generation is not None:  # logged before the image moves: a reader of the new revision finds it
            self.changes.append(st.id, Delta(st.revision, revision.new, tuple(deletes), tuple(inserts)))
        copy = self._query_image
        if copy is not None and copy.home == st.id:
            if current and copy.revision == st.revision:
                copy.apply(st.revision, revision.new, deletes, inserts)
            else:
                self._query_image = None
        apply_to_image(st, changes, new_extras, revision.new)
        st.seen_generation = self.store.generation
        live.committed(stored, event, mark)  # published under the world's lock: subscribers see seq order
        for listener in list(self._listeners):
            try:
                listener(st.id, changes)
            except Exception:  # the write is committed; a failing observer must not make it look lost
                _log.exception("world listener %r failed", listener)
        return changes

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
        """Change an object's pose (coordinates not given are kept), size, states (merged), mass, material, label or room."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            old = questions.get(st, oid)
            if pose is not None and not isinstance(pose, Pose) and len(pose) < 4:
                pose = {"x": old.pose.x, "y": old.pose.y, "z": old.pose.z, "yaw": old.pose.yaw, **pose}
            if pose is not None and (size, state, mass_kg, material, label, room) == (None,) * 6:
                # A move: the rest of the object is as validated before, so only the pose and the room
                # it locates are new (re-validating the whole spec was ~7 % of a durable move: cProfile,
                # 1,000 moves on a 10k home).
                p = pose if isinstance(pose, Pose) else Pose(**pose)
                return self._apply(st, {oid: old.with_(pose=p, room=st.rooms.locate(p.x, p.y))},  # type: ignore[return-value]
                                   source=source)[oid]
            if size is not None and not isinstance(size, Size) and len(size) < 3:
                size = {"x": old.size.x, "y": old.size.y, "z": old.size.z, **size}
            spec = dict(
                id=oid, cls=old.cls,
                pose=pose if pose is not None else old.pose,
                size=size if size is not None else old.size,
                state={**old.state, **(state or {})}, mass_kg=mass_kg if mass_kg is not None else old.mass_kg,
                material=material if material is not None else old.material,
                room=room if room is not None else (old.room if pose is None else None),
                label=label if label is not None else old.label,
            )
            # The states given here are the change; the rest of the old state is what they must agree with.
            kept = {k: v for k, v in old.state.items() if k not in state} if state else old.state
            obj = spec_to_object(spec, self.ontology, st.rooms, kept)
            return self._apply(st, {oid: obj}, source=source)[oid]  # type: ignore[return-value]

    def move(self, home: str, oid: str, pose: Pose | Mapping[str, float], *, source: str = "python") -> TwinObject:
        """Set an object's pose; relations of what it touches are recomputed."""
        return self.update(home, oid, pose=pose, source=source)

    def remove(self, home: str, oid: str, *, source: str = "python") -> None:
        """Delete an object; relations that pointed at it are recomputed."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            questions.get(st, oid)
            self._apply(st, {oid: None}, source=source)

    def apply_changes(self, home: str, objects: Mapping[str, TwinObject | None], *,
                      source: str = "python") -> dict[str, TwinObject | None]:
        """Set whole objects (None removes one) in one write, re-deriving what depends on them."""
        with self._lock, self.store.write_lock:
            st = self._home(home)
            targets: dict[str, TwinObject | None] = {}
            for oid, o in objects.items():
                if o is None:
                    questions.get(st, oid)
                    targets[oid] = None
                else:
                    spec = dict(id=oid, cls=o.cls, pose=o.pose, size=o.size, state=o.state, mass_kg=o.mass_kg,
                                material=o.material, room=o.room, label=o.label)
                    old = st.objects.get(oid)
                    targets[oid] = spec_to_object(spec, self.ontology, st.rooms, old.state if old else None)
            return self._apply(st, targets, source=source) if targets else {}

    def fork(self, home: str) -> World:
        """An in-memory copy of one home (same ontology) to try changes on without touching this world."""
        st = self._home(home)
        copy = World(EmbeddedStore(None), self.ontology)
        copy._write_new_home(home, st.label, dict(st.rooms), dict(st.objects), dict(st.extras))
        return copy

    # --- reads and planning questions ----------------------------------------------------------
    def get(self, home: str, oid: str) -> TwinObject:
        """One object by id."""
        return questions.get(self._home(home), oid)

    def rooms(self, home: str) -> list[Room]:
        """The rooms of a home."""
        return list(self._home(home).rooms.values())

    def home_revision(self, home: str) -> str:
        """The revision of a home graph: a new value at every committed write to it."""
        return self._home(home).revision

    def home_label(self, home: str) -> str | None:
        """The label of a home (None if it has none)."""
        return self._home(home).label

    def objects(self, home: str, *, affordance: str | None = None, cls: str | None = None,
                room: str | None = None, state: Mapping[str, Any] | None = None, inside: str | None = None,
                on_top_of: str | None = None, near: str | None = None,
                limit: int | None = None, offset: int = 0) -> list[TwinObject]:
        """Objects matching every given filter (class filters include subclasses), ordered by id."""
        return questions.select(self._home(home), self.ontology, affordance=affordance, cls=cls, room=room,
                                state=state, inside=inside, on_top_of=on_top_of, near=near, limit=limit,
                                offset=offset)

    def heaters_for(self, home: str, oid: str) -> list[TwinObject]:
        """Appliances that can heat the object."""
        st = self._home(home)
        return [st.objects[a] for a in questions.get(st, oid).heated_by]

    def coolers_for(self, home: str, oid: str) -> list[TwinObject]:
        """Appliances that can cool the object."""
        st = self._home(home)
        return [st.objects[a] for a in questions.get(st, oid).cooled_by]

    def heatable(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Every object that some appliance can heat, with those appliances."""
        return questions.thermal_pairs(self._home(home), "CanBeHeated", "heated_by")

    def coolable(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Every object that some appliance can cool, with those appliances."""
        return questions.thermal_pairs(self._home(home), "CanBeCooled", "cooled_by")

    def why_not_heat(self, home: str, oid: str, appliance: str, mode: str = "heat") -> tuple[bool, str]:
        """Whether the appliance can heat (or cool) the object, with the rule that decides it."""
        st = self._home(home)
        return thermal_check(self.ontology, questions.get(st, oid), questions.get(st, appliance), mode)  # type: ignore[arg-type]

    def contents(self, home: str, oid: str) -> list[TwinObject]:
        """Objects inside a receptacle."""
        return questions.contents(self._home(home), oid)

    def closed_receptacles(self, home: str) -> list[tuple[TwinObject, list[TwinObject]]]:
        """Openable receptacles that are closed, with what is inside each."""
        return questions.closed_receptacles(self._home(home))

    def closed_openables(self, home: str) -> list[TwinObject]:
        """Openable objects that are closed."""
        return self.objects(home, affordance="Openable", state={"isOpen": False})
