"""RDF encoding of homes and objects: object → facts, and triples → validated objects."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import pyoxigraph as ox

from .errors import InvalidStateError, SceneError, TwinError, UnknownClassError
from .objects import Pose, Relations, Size, TwinObject, check_id, check_mass
from .ontology import BOOLEAN_STATES, ENUM_STATES, FLOAT_STATES, H, OWL, RDF_TYPE, RDFS, Ontology, Term

HOME_NS = "https://w3id.org/semantic-twin/home/"
EVENTS_NS = "https://w3id.org/semantic-twin/events/"  # a home's events graph: EVENTS_NS + home
TWIN = "https://w3id.org/semantic-twin/twin#"
ONTOLOGY_GRAPH = "https://w3id.org/semantic-twin/graph/ontology"
INFERRED_GRAPH = "https://w3id.org/semantic-twin/graph/ontology-inferred"
REVISION = TWIN + "revision"

XSD_DOUBLE = "http://www.w3.org/2001/XMLSchema#double"
XSD_BOOLEAN = "http://www.w3.org/2001/XMLSchema#boolean"

_T = f"<{RDF_TYPE}>"
_LABEL = f"<{RDFS}label>"
_POSE = {k: f"<{H}{k}>" for k in ("x", "y", "z", "yaw")}
_SIZE = {k: f"<{H}size{k.upper()}>" for k in ("x", "y", "z")}
_MASS = f"<{H}mass>"
_MATERIAL = f"<{H}material>"
_ROOM = f"<{H}inRoom>"
_ON = f"<{H}onTopOf>"
_IN = f"<{H}inside>"
_NEAR = f"<{H}near>"
_HEATED = f"<{H}canBeHeatedBy>"
_COOLED = f"<{H}canBeCooledBy>"
_STATE = {s: f"<{H}{s}>" for s in (*BOOLEAN_STATES, *ENUM_STATES, *FLOAT_STATES)}
_DERIVED = {_ON, _IN, _NEAR, _HEATED, _COOLED, f"<{H}inHome>", f"<{TWIN}revision>"}
_ROOM_BOUNDS = ("minX", "minY", "maxX", "maxY")

Fact = tuple[str, str]  # (predicate, object) in N-Triples syntax, for one subject


def home_iri(home: str) -> str:
    return HOME_NS + home


def object_iri(home: str, oid: str) -> str:
    return f"{HOME_NS}{home}/{oid}"


def _double(v: float) -> str:
    return f'"{float(v)!r}"^^<{XSD_DOUBLE}>'


def _bool(v: bool) -> str:
    return f'"{"true" if v else "false"}"^^<{XSD_BOOLEAN}>'


def _literal(text: str) -> str:
    return str(ox.Literal(text))


@dataclass(frozen=True)
class Room:
    """A room of a home, with optional floor bounds (m) that place objects in it."""

    id: str
    cls: str = "Room"
    label: str | None = None
    bounds: tuple[float, float, float, float] | None = None  # min x, min y, max x, max y

    def contains(self, x: float, y: float) -> bool:
        if self.bounds is None:
            return False
        x0, y0, x1, y1 = self.bounds
        return x0 <= x <= x1 and y0 <= y <= y1


class Rooms(dict[str, Room]):
    """A home's rooms by id, with a floor grid for locating a point among many rooms (never mutated)."""

    _grid: dict[tuple[int, int], list[Room]] | None = None

    def locate(self, x: float, y: float) -> str | None:
        """The id of the first room whose bounds contain (x, y), if any."""
        if len(self) <= 8:
            return next((r.id for r in self.values() if r.contains(x, y)), None)
        if self._grid is None:
            grid: dict[tuple[int, int], list[Room]] = defaultdict(list)
            for r in self.values():
                if r.bounds is not None:
                    x0, y0, x1, y1 = r.bounds
                    for i in range(math.floor(x0), math.floor(x1) + 1):
                        for j in range(math.floor(y0), math.floor(y1) + 1):
                            grid[(i, j)].append(r)
            self._grid = grid
        return next((r.id for r in self._grid.get((math.floor(x), math.floor(y)), ()) if r.contains(x, y)), None)


def room_facts(home: str, room: Room) -> list[tuple[str, str, str]]:
    s = f"<{object_iri(home, room.id)}>"
    out = [(s, _T, f"<{H}{room.cls}>"), (f"<{home_iri(home)}>", f"<{H}hasRoom>", s)]
    if room.label:
        out.append((s, _LABEL, _literal(room.label)))
    if room.bounds:
        out += [(s, f"<{H}{k}>", _double(v)) for k, v in zip(_ROOM_BOUNDS, room.bounds)]
    return out


def home_facts(home: str, label: str | None) -> list[tuple[str, str, str]]:
    s = f"<{home_iri(home)}>"
    out = [(s, _T, f"<{H}Home>")]
    if label:
        out.append((s, _LABEL, _literal(label)))
    return out


def _state_facts(home: str, state: Mapping[str, Any]) -> list[Fact]:
    facts = []
    for name, value in state.items():
        if name in BOOLEAN_STATES:
            facts.append((_STATE[name], _bool(value)))
        elif name in FLOAT_STATES:
            facts.append((_STATE[name], _double(value)))
        else:
            facts.append((_STATE[name], f"<{H}{value}>"))
    return facts


def _relation_facts(home: str, r: Relations) -> list[Fact]:
    facts = [(_ON, f"<{object_iri(home, r.on_top_of)}>")] if r.on_top_of else []
    if r.inside:
        facts.append((_IN, f"<{object_iri(home, r.inside)}>"))
    return facts + [(_NEAR, f"<{object_iri(home, n)}>") for n in r.near]


# An object's facts by the field of TwinObject they encode, each field's under predicates of its own, and
# whether equal values always encode alike (not so for floats: 0.0 == -0.0). A change re-encodes only the
# fields it replaced (`changed_facts`).
_FIELD_FACTS: tuple[tuple[str, bool, Callable[[str, Any], list[Fact]]], ...] = (
    ("types", True, lambda home, types: [(_T, f"<{H}{t}>") for t in types]),
    ("pose", False, lambda home, p: [(_POSE["x"], _double(p.x)), (_POSE["y"], _double(p.y)),
                                     (_POSE["z"], _double(p.z)), (_POSE["yaw"], _double(p.yaw))]),
    ("size", False, lambda home, s: [(_SIZE["x"], _double(s.x)), (_SIZE["y"], _double(s.y)),
                                     (_SIZE["z"], _double(s.z))]),
    ("label", True, lambda home, label: [(_LABEL, _literal(label))] if label else []),
    ("mass_kg", False, lambda home, mass: [(_MASS, _double(mass))] if mass is not None else []),
    ("material", True, lambda home, material: [(_MATERIAL, f"<{H}{material}>")] if material else []),
    ("state", False, _state_facts),
    ("room", True, lambda home, room: [(_ROOM, f"<{object_iri(home, room)}>")] if room else []),
    ("relations", True, _relation_facts),
    ("heated_by", True, lambda home, ids: [(_HEATED, f"<{object_iri(home, n)}>") for n in ids]),
    ("cooled_by", True, lambda home, ids: [(_COOLED, f"<{object_iri(home, n)}>") for n in ids]),
)


def object_facts(home: str, o: TwinObject, extra: frozenset[Fact] = frozenset()) -> frozenset[Fact]:
    """Every fact the store holds about one object: type closure, geometry, states, derived relations."""
    facts: list[Fact] = []
    for name, _, encode in _FIELD_FACTS:
        facts += encode(home, getattr(o, name))
    return frozenset(facts) | extra


def changed_facts(home: str, old: TwinObject, new: TwinObject) -> tuple[set[Fact], set[Fact]]:
    """The facts of `old` that `new` has not, and those of `new` that `old` has not (extras aside).

    Only the fields whose values differ are encoded: a move re-encodes its pose and relations, not the object.
    """
    gone: set[Fact] = set()
    added: set[Fact] = set()
    for name, exact, encode in _FIELD_FACTS:
        a, b = getattr(old, name), getattr(new, name)
        if a is b or (exact and a == b):
            continue
        before, after = set(encode(home, a)), set(encode(home, b))
        gone |= before - after
        added |= after - before
    return gone, added


@dataclass
class DecodedHome:
    """A home read from triples: its label, rooms, and objects (derived relations not yet computed)."""

    label: str | None = None
    rooms: Rooms = field(default_factory=Rooms)
    objects: dict[str, TwinObject] = field(default_factory=dict)
    extras: dict[str, frozenset[Fact]] = field(default_factory=dict)
    revision: str | None = None


def _term_value(term: Term) -> Any:
    if isinstance(term, ox.Literal):
        dt = term.datatype.value
        if dt == XSD_BOOLEAN:
            return term.value == "true"
        if dt in (XSD_DOUBLE, "http://www.w3.org/2001/XMLSchema#decimal",
                  "http://www.w3.org/2001/XMLSchema#integer", "http://www.w3.org/2001/XMLSchema#float"):
            try:
                return float(term.value)
            except ValueError:
                return term.value
        return term.value
    return term.value


def _local_id(iri: str, home: str) -> str | None:
    prefix = object_iri(home, "")
    return iri[len(prefix):] if iri.startswith(prefix) else None


def decode_home(home: str, triples: list[ox.Triple], onto: Ontology, *, source: str) -> DecodedHome:
    """Validate and decode a home's triples (a scene file or a stored graph) into rooms and objects."""
    out = DecodedHome()
    home_subject = home_iri(home)
    by_subject: dict[str, list[ox.Triple]] = defaultdict(list)
    for t in triples:
        if isinstance(t.subject, ox.NamedNode):
            by_subject[t.subject.value].append(t)
        else:
            raise SceneError(f"{source}: blank-node subjects are not supported ({t})")
    for t in by_subject.pop(home_subject, []):
        p = t.predicate.value
        if p == RDFS + "label":
            out.label = t.object.value
        elif p == REVISION:
            # Several revision triples mean two writers raced on a store without serialisable updates
            # (oxigraph serve); the set, joined, is the revision, and the next write collapses it.
            out.revision = "|".join(sorted(filter(None, (out.revision or "").split("|") + [t.object.value])))
    room_class = onto.descendants.get("Room", frozenset({"Room"}))
    object_subjects = []
    for s, ts in by_subject.items():
        types = {t.object.value[len(H):] for t in ts if t.predicate.value == RDF_TYPE and t.object.value.startswith(H)}
        oid = _local_id(s, home)
        if oid is None:
            raise SceneError(f"{source}: subject <{s}> is not in the home namespace {object_iri(home, '')}")
        if types & room_class:
            props = {t.predicate.value[len(H):]: _term_value(t.object) for t in ts if t.predicate.value.startswith(H)}
            label = next((t.object.value for t in ts if t.predicate.value == RDFS + "label"), None)
            bounds = tuple(props[k] for k in _ROOM_BOUNDS) if all(k in props for k in _ROOM_BOUNDS) else None
            cls = min(types & room_class, key=lambda c: -len(onto.ancestors.get(c, ())))
            out.rooms[check_id(oid, "room id")] = Room(oid, cls, label, bounds)
        else:
            object_subjects.append((oid, ts))
    for oid, ts in object_subjects:
        try:
            obj, extra = decode_object(home, oid, ts, onto, out.rooms)
        except TwinError as exc:
            raise type(exc)(f"{source}: object {oid!r}: {exc}") from exc
        out.objects[oid] = obj
        out.extras[oid] = extra
    return out


def decode_object(home: str, oid: str, ts: list[ox.Triple], onto: Ontology, rooms: dict[str, Room],
                   previous: Mapping[str, Any] | None = None) -> tuple[TwinObject, frozenset[Fact]]:
    """Validate one object's triples into a TwinObject plus the facts the model does not interpret."""
    check_id(oid)
    types: set[str] = set()
    values: dict[str, Any] = {}
    extra: set[Fact] = set()
    for t in ts:
        p = t.predicate.value
        po = (str(t.predicate), str(t.object))
        if p == RDF_TYPE:
            if t.object.value.startswith(H):
                types.add(t.object.value[len(H):])
            elif t.object.value != OWL + "NamedIndividual":
                extra.add(po)
            continue
        if po[0] in _DERIVED:
            continue
        if p == RDFS + "label":
            values["label"] = t.object.value
        elif p.startswith(H):
            name = p[len(H):]
            if name in values:
                raise InvalidStateError(f"{name} is given twice")
            values[name] = _term_value(t.object)
        else:
            extra.add(po)
    unknown = sorted(t for t in types if t not in onto.ancestors)
    if unknown:
        raise UnknownClassError(f"unknown class {unknown[0]!r}")
    if not types:
        raise UnknownClassError("no household class (rdf:type) given")
    # The asserted class is the one type that every other type is an ancestor of.
    minimal = [t for t in types if not any(o != t and onto.is_a(o, t) for o in types)]
    if len(minimal) != 1:
        raise UnknownClassError(f"an object has exactly one class; found {', '.join(sorted(minimal))}")
    cls = onto.check_class(minimal[0])
    state = {}
    for name in (*BOOLEAN_STATES, *ENUM_STATES, *FLOAT_STATES):
        if name in values:
            v = values.pop(name)
            if name in ENUM_STATES and isinstance(v, str) and v.startswith(H):
                v = v[len(H):]
            state[name] = v
    try:
        pose = Pose(values.pop("x"), values.pop("y"), values.pop("z", 0.0), values.pop("yaw", 0.0))
        size = Size(values.pop("sizeX"), values.pop("sizeY"), values.pop("sizeZ"))
    except KeyError as exc:
        raise SceneError(f"missing {exc.args[0]}") from None
    room = values.pop("inRoom", None)
    if room is not None:
        room = _local_id(room, home) or room
    material = values.pop("material", None)
    if isinstance(material, str) and material.startswith(H):
        material = material[len(H):]
    spec = dict(id=oid, cls=cls, pose=pose, size=size, state=state, mass_kg=values.pop("mass", None),
                material=material, room=room, label=values.pop("label", None))
    for name in list(values):
        extra.add((f"<{H}{name}>", _nt_value(values.pop(name))))
    return spec_to_object(spec, onto, rooms, previous), frozenset(extra)


def _nt_value(v: Any) -> str:
    if isinstance(v, bool):
        return _bool(v)
    if isinstance(v, float):
        return _double(v)
    if isinstance(v, str) and v.startswith(("http://", "https://")):
        return f"<{v}>"
    return _literal(str(v))


def reconcile_openness(state: dict[str, Any], previous: Mapping[str, Any] | None) -> dict[str, Any]:
    """`state` with isOpen and openness agreeing (open exactly when openness > 0).

    Where they disagree and only one of them differs from `previous`, that one wins and the other
    follows (closing sets openness 0, opening a closed one sets it 1); otherwise they contradict.
    """
    if "isOpen" not in state or "openness" not in state or state["isOpen"] == (state["openness"] > 0):
        return state
    prev = previous or {}
    if prev.get("openness") == state["openness"] and prev.get("isOpen") != state["isOpen"]:
        return {**state, "openness": 1.0 if state["isOpen"] else 0.0}
    if prev.get("isOpen") == state["isOpen"] and prev.get("openness") != state["openness"]:
        return {**state, "isOpen": state["openness"] > 0}
    raise InvalidStateError(f"isOpen {str(state['isOpen']).lower()} contradicts openness {state['openness']}: "
                            "an object is open exactly when its openness is above 0")


def spec_to_object(spec: dict[str, Any], onto: Ontology, rooms: dict[str, Room],
                   previous: Mapping[str, Any] | None = None) -> TwinObject:
    """Validate a plain description of an object (id, cls, pose, size, state, …) into a TwinObject.

    `previous` is the object's state before this change, if it had one (see `reconcile_openness`).
    """
    oid = check_id(spec["id"])
    cls = onto.check_class(spec["cls"])
    pose = spec["pose"] if isinstance(spec["pose"], Pose) else Pose(**spec["pose"])
    size = spec["size"] if isinstance(spec["size"], Size) else Size(**spec["size"])
    state = {k: onto.check_state(cls, k, v) for k, v in (spec.get("state") or {}).items()}
    state = reconcile_openness(state, previous)
    material = spec.get("material")
    if material is not None:
        material = onto.check_material(material)
    room = spec.get("room")
    if room is None:
        room = rooms.locate(pose.x, pose.y) if isinstance(rooms, Rooms) else Rooms(rooms).locate(pose.x, pose.y)
    elif room not in rooms:
        raise SceneError(f"unknown room {room!r}; rooms: {', '.join(sorted(rooms)) or 'none'}")
    types = tuple(sorted(onto.closure(cls)))
    return TwinObject(
        id=oid, cls=cls, pose=pose, size=size, state=state, mass_kg=check_mass(spec.get("mass_kg")),
        material=material, room=room, label=spec.get("label"), types=types,
        affordances=tuple(onto.affordances(cls)),
    )
