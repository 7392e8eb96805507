"""The twin's objects in all three layers, kept current from a World's change notifications."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

import rerun as rr

from semantic_twin.objects import TwinObject

from .household import clear_object, is_robot, log_objects
from .semantic import label_lifts, log_map, log_relations, log_semantic_labels


class SceneLog:
    """The objects of one home as last logged; `apply(changes)` logs what a write changed.

    Boxes and labels are logged per changed object; the relation arrows and the semantic map (which
    depend on every object) are re-logged whole. The robot's object is kept (its label moves with it)
    but drawn by `RobotView`, not as a box; `on_robot_moved` is called with it when its pose changes.
    """

    def __init__(self, objects: Iterable[TwinObject], home_label: str | None = None) -> None:
        self.objects: dict[str, TwinObject] = {o.id: o for o in objects}
        self.home_label = home_label
        self.on_robot_moved: Callable[[TwinObject], None] | None = None
        self.lifts: dict[str, float] = label_lifts(self.objects.values())

    def log_all(self, rec: rr.RecordingStream) -> None:
        """Every object, the arrows and the map, at the current time."""
        objs = list(self.objects.values())
        log_objects(rec, objs)
        self.lifts = label_lifts(objs)
        log_semantic_labels(rec, objs, self.lifts)
        log_relations(rec, self.objects)
        log_map(rec, self.objects, self.home_label)

    def apply(self, rec: rr.RecordingStream, changes: Mapping[str, TwinObject | None]) -> list[str]:
        """Log a committed write's changes at the current time; return the ids that changed visibly."""
        changed = []
        for oid, o in changes.items():
            old = self.objects.get(oid)
            if o is None:
                if old is not None:
                    self.objects.pop(oid)
                    clear_object(rec, oid)
                    changed.append(oid)
                continue
            self.objects[oid] = o
            if old is not None and (old.pose, old.size, old.state, old.relations, old.cls) == \
                    (o.pose, o.size, o.state, o.relations, o.cls):
                continue
            changed.append(oid)
            log_objects(rec, [o])
            if is_robot(o) and self.on_robot_moved is not None and (old is None or old.pose != o.pose):
                self.on_robot_moved(o)
        if changed:
            lifts = label_lifts(self.objects.values())
            relabel = [o for oid, o in self.objects.items()
                       if oid in changed or lifts.get(oid) != self.lifts.get(oid)]
            self.lifts = lifts
            log_semantic_labels(rec, relabel, lifts)
            log_relations(rec, self.objects)
            log_map(rec, self.objects, self.home_label)
        return changed
