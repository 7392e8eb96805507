"""The in-process image of one home: its objects, spatial grid and type index, pending-change overlays, its facts."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field
from typing import Any

from .. import codec
from ..codec import Fact, Rooms, changed_facts, object_facts, object_iri
from ..objects import TwinObject
from ..relations import SpatialIndex
from ..robot_parts import RobotParts


@dataclass
class HomeState:
    """The in-process image of one home graph, valid while the store's revision matches."""

    id: str
    label: str | None
    revision: str
    rooms: Rooms = field(default_factory=Rooms)
    objects: dict[str, TwinObject] = field(default_factory=dict)
    extras: dict[str, frozenset[Fact]] = field(default_factory=dict)
    index: SpatialIndex = field(default_factory=SpatialIndex)
    _by_type: dict[str, set[str]] | None = None
    # The embedded store's write counter when this image was last known current (not pickled).
    seen_generation: int | None = None
    # The live robots' part boxes ("<robot>/<part>"), posed from their states (not pickled: re-posed on load).
    parts: RobotParts = field(default_factory=RobotParts)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "seen_generation": None, "parts": RobotParts()}

    def ids_of_type(self, cls: str) -> set[str]:
        """Ids of the objects whose type closure holds `cls` (index built on first use, then maintained)."""
        if self._by_type is None:
            by_type: dict[str, set[str]] = {}
            for oid, o in self.objects.items():
                for t in o.types:
                    by_type.setdefault(t, set()).add(oid)
            self._by_type = by_type
        return self._by_type.get(cls, set())

    def reset_type_index(self) -> None:
        """Forget the type index (every object's types changed); it is rebuilt on next use."""
        self._by_type = None

    def reindex(self, oid: str, old: TwinObject | None, new: TwinObject | None) -> None:
        """Keep the type index in step with one object's change."""
        if self._by_type is None or (old is not None and new is not None and old.types == new.types):
            return
        for t in old.types if old is not None else ():
            self._by_type.get(t, set()).discard(oid)
        for t in new.types if new is not None else ():
            self._by_type.setdefault(t, set()).add(oid)


class Overlay(MutableMapping[str, TwinObject]):
    """A home's objects with pending changes laid over them, without copying the whole dict."""

    _GONE = object()

    def __init__(self, base: Mapping[str, TwinObject]) -> None:
        self.base = base
        self.changed: dict[str, Any] = {}

    def __getitem__(self, oid: str) -> TwinObject:
        v = self.changed.get(oid, None) if oid in self.changed else self.base[oid]
        if v is None or v is Overlay._GONE:
            raise KeyError(oid)
        return v

    def __setitem__(self, oid: str, obj: TwinObject) -> None:
        self.changed[oid] = obj

    def __delitem__(self, oid: str) -> None:
        self[oid]  # KeyError if absent
        self.changed[oid] = Overlay._GONE

    def __contains__(self, oid: object) -> bool:
        if oid in self.changed:
            return self.changed[oid] is not Overlay._GONE
        return oid in self.base

    def __iter__(self) -> Iterator[str]:
        for oid in self.base:
            if self.changed.get(oid) is not Overlay._GONE:
                yield oid
        for oid, v in self.changed.items():
            if oid not in self.base and v is not Overlay._GONE:
                yield oid

    def __len__(self) -> int:
        return sum(1 for _ in self)


def home_ntriples(state: HomeState) -> list[str]:
    """N-Triples lines of a home image: the home, its rooms, and every object's facts (no revision)."""
    home = state.id
    lines = [f"{s} {p} {o} ." for s, p, o in codec.home_facts(home, state.label)]
    for room in state.rooms.values():
        lines += [f"{s} {p} {o} ." for s, p, o in codec.room_facts(home, room)]
    for o in state.objects.values():
        s = f"<{object_iri(home, o.id)}>"
        lines += [f"{s} {p} {v} ." for p, v in object_facts(home, o, state.extras.get(o.id, frozenset()))]
    return lines


def fact_diff(state: HomeState, new: Mapping[str, TwinObject | None],
              new_extras: Mapping[str, frozenset[Fact]]) -> tuple[list[str], list[str]]:
    """The N-Triples facts to delete and to insert to turn the image's objects into `new` (None: removed)."""
    deletes: list[str] = []
    inserts: list[str] = []
    for oid, obj in new.items():
        s = f"<{object_iri(state.id, oid)}>"
        old = state.objects.get(oid)
        extra_old = state.extras.get(oid, frozenset())
        extra_new = new_extras.get(oid, extra_old)
        if old is not None and obj is not None and extra_new == extra_old:
            # (old facts | extra) - (new facts | extra) is (old facts - new facts) - extra, and the reverse.
            gone, added = changed_facts(state.id, old, obj)
            gone, added = gone - extra_old, added - extra_old
        else:
            before = object_facts(state.id, old, extra_old) if old is not None else frozenset()
            after = object_facts(state.id, obj, extra_new) if obj is not None else frozenset()
            gone, added = set(before - after), set(after - before)
        deletes += [f"{s} {p} {v} ." for p, v in gone]
        inserts += [f"{s} {p} {v} ." for p, v in added]
    return deletes, inserts


def apply_to_image(state: HomeState, new: Mapping[str, TwinObject | None],
                   new_extras: Mapping[str, frozenset[Fact]], revision: str) -> None:
    """Bring the image to a committed change: objects, extras, type index and revision."""
    state.revision = revision
    for oid, obj in new.items():
        state.reindex(oid, state.objects.get(oid), obj)
        if obj is None:
            state.objects.pop(oid, None)
            state.extras.pop(oid, None)
        else:
            state.objects[oid] = obj
            if oid in new_extras:
                state.extras[oid] = new_extras[oid]
