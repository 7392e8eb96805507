"""What a home's geometry and rules imply: relations and thermal links of objects, and of a change to them.

Plain functions over a `HomeState` and the ontology; nothing here reads or writes a store.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from ..objects import Relations, TwinObject
from ..ontology import Ontology
from ..relations import NEAR_M, Box, holds, relations_of
from ..thermal import thermal_check
from .image import HomeState, Overlay

Agents = Mapping[str, set[str]]  # "heat"/"cool" → ids of the appliances that can
_AGENT_CLASS = {"heat": "Heatable", "cool": "Coolable"}
_PATIENT_CLASS = {"heat": "CanBeHeated", "cool": "CanBeCooled"}


def is_receptacle(onto: Ontology, state: HomeState) -> Callable[[str], bool]:
    """Whether an object id of the home names a receptacle (what `inside` may point at)."""
    return lambda oid: onto.is_a(state.objects[oid].cls, "Receptacle") if oid in state.objects else False


def with_robot_parts(state: HomeState, oid: str, box: Box, rel: Relations) -> Relations:
    """`rel` with `near` extended by the live robots' parts: a robot is near what is near any of its parts."""
    if not len(state.parts):
        return rel
    near = set(rel.near) | state.parts.near_robots(box, exclude=oid)
    for ids in state.parts.near_parts(oid, state.index, state.objects).values():
        near |= set(ids)
    return rel if near == set(rel.near) else Relations(rel.on_top_of, rel.inside, tuple(sorted(near)))


def _robot_nearness(state: HomeState, oid: str, box: Box, near: set[str], targets: Mapping[str, object]) -> None:
    """Add to `near` what the robots' parts imply between `oid` and the changed objects (in place)."""
    if not len(state.parts):
        return
    for t in targets:
        if t in state.parts.by_robot and t != oid and state.parts.near(t, box):
            near.add(t)  # a changed robot whose parts are near this object
    if oid in state.parts.by_robot:
        for t in targets:
            if t != oid and t in state.objects and state.parts.near(oid, state.index.box(t)):
                near.add(t)  # a changed object near this robot's parts


def derive(onto: Ontology, state: HomeState, o: TwinObject, thermal: bool = True,
           agents: Agents | None = None) -> TwinObject:
    """`o` with its relations (from the home's spatial index and robot parts) and, if `thermal`, its thermal links."""
    box = state.index.box(o.id)
    o = o.with_(relations=with_robot_parts(state, o.id, box,
                                           relations_of(o.id, box, state.index, is_receptacle(onto, state))))
    if thermal:
        o = o.with_(heated_by=agents_for(onto, state, o, "heat", agents),
                    cooled_by=agents_for(onto, state, o, "cool", agents))
    return o


def agents_for(onto: Ontology, state: HomeState, patient: TwinObject, mode: str,
               agents: Agents | None = None) -> tuple[str, ...]:
    """Ids of the appliances that can heat (cool) `patient`, among `agents[mode]` (default: the type index)."""
    if not onto.is_a(patient.cls, _PATIENT_CLASS[mode]):
        return ()
    ids = agents[mode] if agents is not None else state.ids_of_type(_AGENT_CLASS[mode])
    found = []
    for aid in ids:
        a = state.objects.get(aid)
        if a is not None and thermal_check(onto, patient, a, mode)[0]:  # type: ignore[arg-type]
            found.append(aid)
    return tuple(sorted(found))


def derive_thermal_all(onto: Ontology, state: HomeState) -> None:
    """Recompute every object's thermal links in place (one pass over the appliances)."""
    heaters = [a for a in state.objects.values() if onto.is_a(a.cls, "Heatable")]
    coolers = [a for a in state.objects.values() if onto.is_a(a.cls, "Coolable")]
    for oid, o in state.objects.items():
        hb = tuple(sorted(a.id for a in heaters if thermal_check(onto, o, a, "heat")[0])) \
            if onto.is_a(o.cls, "CanBeHeated") else ()
        cb = tuple(sorted(a.id for a in coolers if thermal_check(onto, o, a, "cool")[0])) \
            if onto.is_a(o.cls, "CanBeCooled") else ()
        if hb != o.heated_by or cb != o.cooled_by:
            state.objects[oid] = o.with_(heated_by=hb, cooled_by=cb)


def derive_all(onto: Ontology, state: HomeState, objects: Mapping[str, TwinObject]) -> None:
    """Fill an empty image with `objects`, their relations and thermal links, and its indexes."""
    for o in objects.values():
        state.index.put(o.id, Box(o.pose, o.size))
    state.objects = dict(objects)
    for oid in objects:
        state.objects[oid] = derive(onto, state, state.objects[oid], thermal=False)
    derive_thermal_all(onto, state)
    state.ids_of_type("HouseholdObject")  # build the type index now, not on the first write
    state.rooms.locate(0.0, 0.0)  # and the room grid (a many-room home)


def retype_all(onto: Ontology, state: HomeState) -> None:
    """Re-derive every object's type closure and affordances (the ontology changed), then thermal links."""
    for o in list(state.objects.values()):
        state.objects[o.id] = o.with_(types=tuple(sorted(onto.closure(o.cls))),
                                      affordances=tuple(onto.affordances(o.cls)))
    state.reset_type_index()
    derive_thermal_all(onto, state)


def neighbour_relations(onto: Ontology, state: HomeState, o: TwinObject,
                        targets: Mapping[str, TwinObject | None]) -> Relations:
    """Relations of an object near the changed ones: recomputed fully only if its support or container may change."""
    box = state.index.box(o.id)
    rel = o.relations
    near = set(rel.near)
    for oid in targets:
        near.discard(oid)
        if oid in (rel.on_top_of, rel.inside):
            break
        if oid not in state.objects:
            continue
        other = state.index.box(oid)
        # Holding needs the boxes to touch, nearness a gap of at most NEAR_M: most neighbours in the grid
        # cells around a change are farther, and only this one test is spent on them.
        if box.gap(other) > NEAR_M:
            continue
        if holds(other, box):
            break
        if not holds(box, other):
            near.add(oid)
    else:
        # Only nearness to the changed objects can differ, adjusted above for them alone. Nearness to the
        # robots' parts changes only with a changed robot or object (a robot's own motion re-derives what
        # it flips near or away from: live_world.set_robot_state).
        _robot_nearness(state, o.id, box, near, targets)
        return rel if near == set(rel.near) else Relations(rel.on_top_of, rel.inside, tuple(sorted(near)))
    return with_robot_parts(state, o.id, box, relations_of(o.id, box, state.index, is_receptacle(onto, state)))


IndexUndo = dict[str, Box | None]  # the boxes a change replaced (None: the object was new)


def restore_index(state: HomeState, saved: IndexUndo) -> None:
    """Put back the spatial-index entries a change replaced."""
    for oid, box in saved.items():
        if box is None:
            state.index.remove(oid)
        else:
            state.index.put(oid, box)


def derive_changes(onto: Ontology, st: HomeState,
                   targets: Mapping[str, TwinObject | None]) -> tuple[dict[str, TwinObject | None], IndexUndo]:
    """Every object that changing `targets` (None removes one) changes, derived; plus the index undo.

    The spatial index is left holding the targets' new boxes (undo it with `restore_index` if the
    change is not committed); `st.objects` is left as it was.
    """
    saved_boxes: IndexUndo = {oid: (st.index.box(oid) if oid in st.objects else None) for oid in targets}
    objects_before = st.objects
    view = Overlay(objects_before)
    # The type index's own sets, copied only if a target changes membership: copying them on every
    # write made each one-object move O(home).
    agents = {"heat": st.ids_of_type("Heatable"), "cool": st.ids_of_type("Coolable")}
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
                member = obj is not None and onto.is_a(obj.cls, attr)
                if member != (oid in agents[mode]):
                    agents[mode] = agents[mode] | {oid} if member else agents[mode] - {oid}
            for o in (old, obj):
                if o is not None and (onto.is_a(o.cls, "Heatable") or onto.is_a(o.cls, "Coolable")):
                    if old is None or obj is None or old.size != obj.size or old.cls != obj.cls:
                        thermal_agents_changed = True
        changes: dict[str, TwinObject | None] = {oid: None for oid, o in targets.items() if o is None}
        for oid, obj in targets.items():
            if obj is not None:
                old = objects_before.get(oid)
                same_thermal = old is not None and (old.cls, old.size, old.material) == (obj.cls, obj.size, obj.material)
                obj = derive(onto, st, obj, thermal=not same_thermal, agents=agents)
                if same_thermal:
                    obj = obj.with_(heated_by=old.heated_by, cooled_by=old.cooled_by)
                view[oid] = changes[oid] = obj
        for other in touched - set(targets):
            o = view[other]
            rel = neighbour_relations(onto, st, o, targets)
            if rel is not o.relations and rel != o.relations:
                view[other] = changes[other] = o.with_(relations=rel)
        if thermal_agents_changed:
            for other, o in view.items():
                hb = agents_for(onto, st, o, "heat", agents)
                cb = agents_for(onto, st, o, "cool", agents)
                if hb != o.heated_by or cb != o.cooled_by:
                    view[other] = changes[other] = o.with_(heated_by=hb, cooled_by=cb)
    except BaseException:
        restore_index(st, saved_boxes)
        raise
    finally:
        st.objects = objects_before
    return changes, saved_boxes
