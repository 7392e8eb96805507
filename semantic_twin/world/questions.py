"""The planning questions answered from a home's image: filtered objects, thermal pairs, contents, closed receptacles."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from ..errors import InvalidQueryError, UnknownObjectError
from ..objects import TwinObject
from ..ontology import Ontology
from .image import HomeState

MAX_PAGE = 1_000_000  # the largest limit or offset, as the REST filters allow


def get(st: HomeState, oid: str) -> TwinObject:
    """One object of the home by id."""
    try:
        return st.objects[oid]
    except (KeyError, TypeError):
        raise UnknownObjectError(f"unknown object {oid!r} in home {st.id!r}") from None


def select(st: HomeState, onto: Ontology, *, affordance: str | None = None, cls: str | None = None,
           room: str | None = None, state: Mapping[str, Any] | None = None, inside: str | None = None,
           on_top_of: str | None = None, near: str | None = None,
           limit: int | None = None, offset: int = 0) -> list[TwinObject]:
    """Objects matching every given filter (class filters include subclasses), ordered by id; filters validated."""
    if affordance is not None:
        onto.check_class(affordance)
    if cls is not None:
        onto.check_class(cls)
    checks = {name: onto.check_state_value(name, v) for name, v in (state or {}).items()}
    for ref in (inside, on_top_of, near):
        if ref is not None:
            get(st, ref)
    if room is not None and room not in st.rooms:
        raise UnknownObjectError(f"unknown room {room!r} in home {st.id!r}")
    for name, n in (("limit", limit), ("offset", offset)):
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_PAGE):
            raise InvalidQueryError(f"{name} takes an integer in [0, {MAX_PAGE}], not {n!r}")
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


def thermal_pairs(st: HomeState, patient_class: str, field: str) -> list[tuple[TwinObject, list[TwinObject]]]:
    """Every object of `patient_class` with a non-empty `field` (heated_by / cooled_by), with those appliances."""
    out = []
    for oid in sorted(st.ids_of_type(patient_class)):
        o = st.objects[oid]
        agents = getattr(o, field)
        if agents:
            out.append((o, [st.objects[a] for a in agents]))
    return out


def contents(st: HomeState, oid: str) -> list[TwinObject]:
    """Objects inside a receptacle, ordered by id."""
    get(st, oid)
    return [o for _, o in sorted(st.objects.items()) if o.relations.inside == oid]


def closed_receptacles(st: HomeState) -> list[tuple[TwinObject, list[TwinObject]]]:
    """Openable receptacles that are closed, with what is inside each."""
    closed = sorted(oid for oid in st.ids_of_type("Openable") & st.ids_of_type("Receptacle")
                    if st.objects[oid].state.get("isOpen") is False)
    inside: dict[str, list[TwinObject]] = {oid: [] for oid in closed}
    for o in st.objects.values():
        if o.relations.inside in inside:
            inside[o.relations.inside].append(o)
    return [(st.objects[oid], sorted(inside[oid], key=lambda o: o.id)) for oid in closed]
