"""The world model: homes of objects kept in a triple store, with derived relations and planning queries.

`facade` holds the public `World`; `image` the in-process image of a home and its facts;
`derivation` what geometry and rules imply (no store); `questions` the planning questions answered
from an image; `confined_update` the SPARQL update confined to one home; `scene` reading a scene
document; `ontology_graphs` the ontology's graphs in the store; `snapshot` pickled images beside the
embedded store.
"""

from .facade import Listener, World
from .sparql_access import PREFIXES, with_prefixes

__all__ = ["PREFIXES", "Listener", "World", "with_prefixes"]
