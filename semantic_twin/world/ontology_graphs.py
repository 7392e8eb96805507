"""The ontology's graphs in the store (asserted and inferred), and homes re-typed when the ontology changed."""

from __future__ import annotations

import uuid
from collections.abc import Callable

import pyoxigraph as ox

from .. import codec
from ..codec import home_iri
from ..ontology import H, RDFS, Ontology, to_ntriples
from ..store import Store
from .derivation import retype_all
from .image import HomeState, home_ntriples


def inferred_ntriples(onto: Ontology) -> list[str]:
    """The ontology's inferred subclass edges as N-Triples lines."""
    return [f"<{H}{c}> <{RDFS}subClassOf> <{H}{a}> ."
            for c, ancestors in sorted(onto.ancestors.items()) for a in sorted(ancestors)]


def sync_ontology(store: Store, onto: Ontology, homes: Callable[[], list[str]],
                  read_home: Callable[[str], HomeState]) -> None:
    """Put this ontology in the store unless it is there already; re-type the homes written under another."""
    marker = f'<{codec.ONTOLOGY_GRAPH}> <{codec.TWIN}contentHash> "{onto.content_hash}"'
    if store.query(f"ASK {{ GRAPH <{codec.ONTOLOGY_GRAPH}> {{ {marker} }} }}"):
        return
    inferred = inferred_ntriples(onto)
    with store.write_lock:
        store.update(f"DROP SILENT GRAPH <{codec.ONTOLOGY_GRAPH}> ; DROP SILENT GRAPH <{codec.INFERRED_GRAPH}>")
        store.load(to_ntriples(onto.triples), ox.RdfFormat.N_TRIPLES, codec.ONTOLOGY_GRAPH)
        store.load("\n".join(inferred).encode(), ox.RdfFormat.N_TRIPLES, codec.INFERRED_GRAPH)
        for home in homes():
            state = read_home(home)
            retype_all(onto, state)
            g = home_iri(home)
            lines = [*home_ntriples(state), f'<{g}> <{codec.REVISION}> "{uuid.uuid4().hex}" .']
            store.update(f"DROP SILENT GRAPH <{g}>")
            store.load("\n".join(lines).encode(), ox.RdfFormat.N_TRIPLES, g)
        store.update(f"INSERT DATA {{ GRAPH <{codec.ONTOLOGY_GRAPH}> {{ {marker} }} }}")
