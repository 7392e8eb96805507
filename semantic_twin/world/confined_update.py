"""A SPARQL update confined to one home: its concrete changes found, refused if they leave the home, read back as objects.

Two ways to find what an update changes, with the same view of the data: the home is the default
graph (beside the ontology, read-only) and the named graph <home>, so plain, WITH and GRAPH forms
all address it.

- Live (the common shapes, see `update_shape`): each WHERE part is evaluated on the live store and its
  solutions instantiate the templates in a small scratch store, giving the concrete deletes and
  inserts. The cost is that of the WHERE part and of the change, not of the home.
- Scratch (everything else, e.g. USING, graph management, a WHERE after another operation): the
  update runs on a scratch copy of the home.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import pyoxigraph as ox

from .. import codec
from ..codec import Fact, home_iri, object_iri
from ..errors import InvalidQueryError, TwinError
from ..objects import TwinObject
from ..ontology import H, RDF_TYPE, Ontology
from ..sparql_text import with_endpoints
from ..store import Store
from .image import HomeState, home_ntriples
from .update_shape import Operation, update_shape

Triples = dict[str, set[ox.Triple]]  # subject IRI → its triples in the home graph


def confined_changes(st: HomeState, onto: Ontology, store: Store,
                     sparql: str) -> tuple[dict[str, TwinObject | None], dict[str, frozenset[Fact]]]:
    """The objects (None: removed) and extra facts that `sparql` changes in the home, validated; nothing is written.

    If it touches any other graph, the ontology, the home's label or rooms, it is refused.
    """
    _check_syntax(sparql)
    found = _live_changes(st, store, sparql)
    before, after = found if found is not None else _scratch_changes(st, onto, sparql)
    return _decode(st, onto, before, after)


NOT_FETCHED = "urn:semantic-twin:not-fetched"  # an IRI no engine fetches: the syntax check's stand-in


def _check_syntax(sparql: str) -> None:
    """Let the real parser judge the whole update first (run on an empty store: no data, no cost).

    SERVICE and LOAD endpoints are swapped for an IRI nothing fetches: the check must not fetch a
    document (the scratch run does, once), and its parse errors must never quote one.
    """
    text, fetches = with_endpoints(sparql, lambda _: NOT_FETCHED)
    try:
        ox.Store().update(text)
    except SyntaxError as exc:
        raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
    except OSError as exc:
        if not fetches:  # with fetches swapped out, an evaluation error is the swapped IRI's
            raise InvalidQueryError(f"SPARQL update failed: {exc}") from exc


def _failed(sparql: str, exc: Exception) -> InvalidQueryError:
    """The error of an update that failed while running, once its syntax passed: a LOAD's names no fetched content."""
    if with_endpoints(sparql, lambda _: NOT_FETCHED)[1]:
        return InvalidQueryError(f"SPARQL update failed: what a LOAD or SERVICE fetched could not be used ({type(exc).__name__}; "
                                 "its content is not quoted back)")
    if isinstance(exc, SyntaxError):
        return InvalidQueryError(f"malformed SPARQL update: {exc}")
    return InvalidQueryError(f"SPARQL update failed: {exc}")


def _live_changes(st: HomeState, store: Store, sparql: str) -> tuple[Triples, Triples] | None:
    """Before and after triples of the subjects the update changes, found on the live store (None: not this shape)."""
    shape = update_shape(sparql)
    if shape is None:
        return None
    g = home_iri(st.id)
    prefix = object_iri(st.id, "")
    net: dict[ox.Triple, bool] = {}  # home-graph triple → present after the update
    for k, (prologue, op) in enumerate(shape.operations):
        if op.kind == "modify":
            if k > 0 or (op.with_iri is not None and op.with_iri != g):
                return None  # its WHERE would have to see the earlier operations' changes / another graph
            solutions = _solutions(store, g, prologue, op)
            if solutions is None:
                return None
            with_clause = f"WITH <{g}> " if op.with_iri else ""
            deletes = _instantiate(prologue, with_clause, op.delete, solutions)
            inserts = _instantiate(prologue, with_clause, op.insert, solutions)
        elif op.kind == "insert_data":
            deletes, inserts = [], _instantiate(prologue, "", op.data, None)
        else:
            deletes, inserts = _instantiate(prologue, "", op.data, None), []
        for q in deletes:
            if q.graph_name == ox.DefaultGraph() or q.graph_name == ox.NamedNode(g):
                t = ox.Triple(q.subject, q.predicate, q.object)
                if _in_home(t, g, prefix):
                    net[t] = False
                elif _exists(store, t, [codec.ONTOLOGY_GRAPH]):
                    raise InvalidQueryError(
                        f"updates may only write subjects of the home (<{prefix}…>), not the ontology or other IRIs")
        for q in inserts:
            if q.graph_name != ox.DefaultGraph() and q.graph_name != ox.NamedNode(g):
                raise InvalidQueryError(f"updates are confined to the home graph <{g}>; this one writes {q.graph_name}")
            t = ox.Triple(q.subject, q.predicate, q.object)
            if not _in_home(t, g, prefix):
                raise InvalidQueryError(
                    f"updates may only write subjects of the home (<{prefix}…>), not the ontology or other IRIs")
            net[t] = True
    before = _subject_triples(store, g, {t.subject.value for t in net})
    after: Triples = {}
    for s, ts in before.items():
        after[s] = set(ts)
    for t, present in net.items():
        (after[t.subject.value].add if present else after[t.subject.value].discard)(t)
    touched = {s for s in before if before[s] != after[s]}
    return {s: before[s] for s in touched}, {s: after[s] for s in touched}


def _in_home(t: ox.Triple, g: str, prefix: str) -> bool:
    return isinstance(t.subject, ox.NamedNode) and (t.subject.value.startswith(prefix) or t.subject.value == g)


def _exists(store: Store, t: ox.Triple, graphs: list[str]) -> bool:
    return bool(store.query(f"ASK {{ {t.subject} {t.predicate} {t.object} }}", default_graph=graphs))


def _solutions(store: Store, g: str, prologue: str, op: Operation) -> tuple[list[str], list[list[Any]]] | None:
    """Variables and rows of the WHERE part on the live store (None: a row holds a blank node or a triple term)."""
    default = [g] if op.with_iri else [g, codec.ONTOLOGY_GRAPH]
    try:
        result = store.query(f"{prologue}\nSELECT * WHERE {op.where}", default_graph=default, named_graphs=[g])
    except InvalidQueryError as exc:
        raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
    names = [v.value for v in result.variables]
    rows = []
    for sol in result:
        row = [sol[n] for n in names]
        if any(isinstance(v, (ox.BlankNode, ox.Triple)) for v in row):
            return None  # VALUES cannot carry them: take the general path
        rows.append(row)
    return names, rows


def _instantiate(prologue: str, with_clause: str, template: str | None,
                 solutions: tuple[list[str], list[list[Any]]] | None) -> list[ox.Quad]:
    """The quads of a template under the given solutions (None: a DATA block), canonicalised by a scratch store."""
    if template is None:
        return []
    scratch = ox.Store()
    if solutions is None:
        text = f"{prologue}\nINSERT DATA {{ {template} }}"
    else:
        names, rows = solutions
        head = " ".join(f"?{n}" for n in names)
        body = " ".join("(" + " ".join("UNDEF" if v is None else str(v) for v in row) + ")" for row in rows)
        text = f"{prologue}\n{with_clause}INSERT {{ {template} }} WHERE {{ VALUES ({head}) {{ {body} }} }}"
    try:
        scratch.update(text)
    except SyntaxError as exc:
        raise InvalidQueryError(f"malformed SPARQL update: {exc}") from exc
    return list(scratch)


def _subject_triples(store: Store, g: str, subjects: set[str]) -> Triples:
    """Every triple of these subjects in the home graph, canonicalised like the instantiated templates."""
    out: Triples = {s: set() for s in subjects}
    if not subjects:
        return out
    # One branch per subject, each a constant-subject lookup (a VALUES join would scan the whole graph).
    branches = " UNION ".join(f"{{ <{s}> ?p ?o BIND(<{s}> AS ?s) }}" for s in sorted(subjects))
    found = store.query(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{g}> {{ {branches} }} }}")
    scratch = ox.Store()
    scratch.extend(ox.Quad(t.subject, t.predicate, t.object) for t in found)
    for q in scratch:
        out[q.subject.value].add(ox.Triple(q.subject, q.predicate, q.object))
    return out


def _scratch_changes(st: HomeState, onto: Ontology, sparql: str) -> tuple[Triples, Triples]:
    """Before and after triples of the subjects the update changes, found by running it on a scratch copy of the home."""
    home = st.id
    g = home_iri(home)
    scratch = ox.Store()
    lines = home_ntriples(st)
    lines.append(f'<{g}> <{codec.REVISION}> "{st.revision}" .')
    default = ox.DefaultGraph()
    scratch.load("\n".join(lines).encode(), format=ox.RdfFormat.N_TRIPLES, to_graph=default)
    scratch.update(f"COPY DEFAULT TO <{g}>")  # inside the store: no second parse of the home
    scratch.extend(ox.Quad(t.subject, t.predicate, t.object, default) for t in onto.triples)
    onto_sig = _signature(onto.triples)
    # Read back through the store, which canonicalises literals ("0.0"^^xsd:double is "0").
    before = _triples(scratch, ox.NamedNode(g))
    try:
        scratch.update(sparql)
    except (SyntaxError, OSError) as exc:
        raise _failed(sparql, exc) from exc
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
    by_before: Triples = {s: set() for s in touched}
    by_after: Triples = {s: set() for s in touched}
    for t in before:
        if t.subject.value in touched:
            by_before[t.subject.value].add(t)
    for t in after:
        if t.subject.value in touched:
            by_after[t.subject.value].add(t)
    return by_before, by_after


def _decode(st: HomeState, onto: Ontology, before: Triples,
            after: Triples) -> tuple[dict[str, TwinObject | None], dict[str, frozenset[Fact]]]:
    """The changed objects and their extra facts, from the before/after triples of the touched subjects; validated."""
    home = st.id
    g = home_iri(home)
    prefix = object_iri(home, "")
    touched = set(after)
    if g in touched or any(s.startswith(prefix) and s[len(prefix):] in st.rooms for s in touched):
        raise InvalidQueryError("updates may change objects, not the home's label or rooms")
    # Only the subjects the update touched are decoded and validated again.
    subset = [t for ts in after.values() for t in ts]
    subset = _drop_replaced_closures(st, onto, {t for ts in before.values() for t in ts}, subset)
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
    for s, now in types_after.items():
        oid = s[len(object_iri(st.id, "")):]
        o = st.objects.get(oid) if s.startswith(object_iri(st.id, "")) else None
        if o is not None and H + o.cls not in now and now:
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
