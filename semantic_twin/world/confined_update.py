"""A SPARQL update confined to one home: run on a scratch copy, refused if it leaves the home, read back as objects."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import pyoxigraph as ox

from .. import codec
from ..codec import Fact, home_iri, object_iri
from ..errors import InvalidQueryError, TwinError
from ..objects import TwinObject
from ..ontology import H, RDF_TYPE, Ontology
from .image import HomeState, home_ntriples


def confined_changes(st: HomeState, onto: Ontology,
                     sparql: str) -> tuple[dict[str, TwinObject | None], dict[str, frozenset[Fact]]]:
    """The objects (None: removed) and extra facts that `sparql` changes in the home, validated; nothing is written.

    The update runs on a scratch copy of the home (and a read-only copy of the ontology); if it
    touches any other graph, the ontology, the home's label or rooms, it is refused.
    """
    home = st.id
    g = home_iri(home)
    scratch = ox.Store()
    lines = home_ntriples(st)
    lines.append(f'<{g}> <{codec.REVISION}> "{st.revision}" .')
    # The home is both the default graph and <g>, so plain, WITH and GRAPH forms all address it;
    # the ontology sits beside it in the default graph for WHERE clauses, read-only.
    default = ox.DefaultGraph()
    scratch.load("\n".join(lines).encode(), format=ox.RdfFormat.N_TRIPLES, to_graph=default)
    scratch.update(f"COPY DEFAULT TO <{g}>")  # inside the store: no second parse of the home
    scratch.extend(ox.Quad(t.subject, t.predicate, t.object, default) for t in onto.triples)
    onto_sig = _signature(onto.triples)
    # Read back through the store, which canonicalises literals ("0.0"^^xsd:double is "0").
    before = _triples(scratch, ox.NamedNode(g))
    try:
        scratch.update(sparql)
    except SyntaxError as exc:
        raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
    except OSError as exc:
        raise InvalidQueryError(f"SPARQL update failed: {exc}") from exc
    graphs = {q.graph_name for q in scratch}
    allowed = {ox.NamedNode(g), default}
    if not graphs <= allowed:
        other = sorted(str(x) for x in graphs - allowed)
        raise InvalidQueryError(f"updates are confined to the home graph <{g}>; this one writes {', '.join(other)}")
    prefix = object_iri(home, "")
    default_after, rest = set(), []
    for t in _triples(scratch, default):
        if isinstance(t.subject, ox.NamedNode) and (t.subject.value.startswith(prefix) or t.subject.value == g):
            default_after.add(t)
        else:
            rest.append(t)
    if _signature(rest) != onto_sig:
        raise InvalidQueryError(f"updates may only write subjects of the home (<{prefix}…>), not the ontology or other IRIs")
    named_after = _triples(scratch, ox.NamedNode(g))
    # Changes made through either address of the home count; the union of both edits wins.
    after = ((before - (before - default_after) - (before - named_after))
             | (default_after - before) | (named_after - before))
    touched = {t.subject.value for t in after ^ before}
    if touched & ({g} | {object_iri(home, r) for r in st.rooms}):
        raise InvalidQueryError("updates may change objects, not the home's label or rooms")
    # Only the subjects the update touched are decoded and validated again.
    subset = [t for t in after if t.subject.value in touched]
    subset = _drop_replaced_closures(st, onto, {t for t in before if t.subject.value in touched}, subset)
    by_subject: dict[str, list[ox.Triple]] = {}
    for t in subset:
        by_subject.setdefault(t.subject.value, []).append(t)
    changed: dict[str, TwinObject | None] = {}
    extras: dict[str, frozenset[Fact]] = {}
    for subject in sorted(touched):
        if not subject.startswith(prefix):
            raise InvalidQueryError(f"updates may only write subjects of the home (<{prefix}…>), not <{subject}>")
        oid = subject[len(prefix):]
        ts = by_subject.get(subject, [])
        if not ts:
            if oid in st.objects:
                changed[oid] = None
            continue
        old = st.objects.get(oid)
        try:
            o, extra = codec.decode_object(home, oid, ts, onto, st.rooms, old.state if old is not None else None)
        except TwinError as exc:
            raise type(exc)(f"the updated home: object {oid!r}: {exc}") from exc
        if old is None or _core(old) != _core(o) or st.extras.get(oid, frozenset()) != extra:
            changed[oid] = o
            extras[oid] = extra
    return changed, extras


def _triples(store: ox.Store, graph: ox.NamedNode | ox.DefaultGraph) -> set[ox.Triple]:
    return {ox.Triple(q.subject, q.predicate, q.object) for q in store.quads_for_pattern(None, None, None, graph)}


def _drop_replaced_closures(st: HomeState, onto: Ontology, before: set[ox.Triple],
                            after: list[ox.Triple]) -> list[ox.Triple]:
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
            drop |= {(s, H + a) for a in onto.closure(o.cls) if H + a not in added}
    return [t for t in after if not (t.predicate == rdf_type and (t.subject.value, t.object.value) in drop)]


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
