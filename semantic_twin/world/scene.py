"""A scene document (one home as RDF) read into its home id and triples."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import pyoxigraph as ox

from .. import codec
from ..errors import SceneError
from ..objects import check_id
from ..ontology import H
from ..rdfsafe import parse_triples, rdf_format


def read_scene(source: Path | bytes, home: str | None = None,
               fmt: ox.RdfFormat | None = None) -> tuple[str, list[ox.Triple], str]:
    """The home id (given, or the scene's one :Home), the scene's triples and a name for messages."""
    if isinstance(source, bytes):
        data, name, fmt = source, "<scene>", fmt or ox.RdfFormat.TURTLE
    else:
        path = Path(source)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SceneError(f"{path}: {exc}") from exc
        name, fmt = str(path), fmt or rdf_format(path)
    try:
        triples = [ox.Triple(t.subject, t.predicate, t.object) for t in parse_triples(data, fmt, name)]
    except SyntaxError as exc:
        raise SceneError(f"{name}: {exc}") from exc
    if home is None:
        homes = {t.subject.value for t in triples if t.object == ox.NamedNode(H + "Home")}
        if len(homes) != 1:
            raise SceneError(f"{name}: a scene describes exactly one :Home, found {len(homes)}")
        iri = homes.pop()
        if not iri.startswith(codec.HOME_NS):
            raise SceneError(f"{name}: home IRI <{iri}> is not under {codec.HOME_NS}")
        home = iri[len(codec.HOME_NS):]
    return check_id(home, "home id"), triples, name


def bundled_scene(name: str) -> bytes:
    """The Turtle of a scene shipped with the package."""
    path = importlib.resources.files("ontology") / "scenes" / f"{name}.ttl"
    if not path.is_file():
        raise SceneError(f"no bundled scene {name!r}")
    return path.read_bytes()
