"""The world's own copy of a home for home-scoped SPARQL (see `home_copy`), made from its image."""

from __future__ import annotations

import pyoxigraph as ox

from .. import codec
from ..codec import home_iri
from ..home_copy import HomeCopy
from ..ontology import Ontology
from .image import HomeState, home_ntriples
from .ontology_graphs import inferred_ntriples


def copy_of_state(st: HomeState, onto: Ontology) -> HomeCopy:
    """The copy of a home image: the same triples as the home's, ontology's and inferred graphs in the store.

    Made from the image rather than with `HomeCopy.from_store`, because this copy is built on a query's
    path: at 10k objects 0.9-1.0 s here against 2.4-2.7 s copying the same store's graphs (/tmp script).
    tests/test_query_image.py holds it to the store's answers across writes.
    """
    g = home_iri(st.id)
    store = ox.Store()
    lines = home_ntriples(st) + inferred_ntriples(onto)
    lines += [f'<{g}> <{codec.REVISION}> "{r}" .' for r in st.revision.split("|")]
    lines.append(f'<{codec.ONTOLOGY_GRAPH}> <{codec.TWIN}contentHash> "{onto.content_hash}" .')
    store.bulk_load("\n".join(lines).encode(), format=ox.RdfFormat.N_TRIPLES)
    store.extend(ox.Quad(t.subject, t.predicate, t.object) for t in onto.triples)
    return HomeCopy(st.id, st.revision, store)


__all__ = ["copy_of_state"]
