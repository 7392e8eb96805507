"""HermiT classification of the TBox through owlready2, cached by the ontology's content hash."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

from .errors import OntologyError

CACHE_VERSION = 1


def default_cache_dir() -> Path:
    """Where classification results are cached when no data directory is given."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "semantic-twin"


def classify(ntriples: bytes, namespace: str, content_hash: str, cache_dir: Path | None) -> dict[str, list[str]]:
    """Named superclasses (reflexive, inferred) of every named class in `namespace`, by local name."""
    cache_file = (cache_dir or default_cache_dir()) / f"classification-{content_hash[:32]}.json"
    if cache_file.exists():
        try:
            cached = json.loads(cache_file.read_text())
            if cached.get("version") == CACHE_VERSION and cached.get("hash") == content_hash:
                return {k: list(v) for k, v in cached["ancestors"].items()}
        except (OSError, ValueError, KeyError):
            pass  # a corrupt cache is recomputed, never trusted
    ancestors = _run_hermit(ntriples, namespace)
    try:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache_file.with_suffix(".tmp")
        tmp.write_text(json.dumps({"version": CACHE_VERSION, "hash": content_hash, "ancestors": ancestors}))
        os.replace(tmp, cache_file)
    except OSError:
        pass  # caching is an optimisation; a read-only cache dir must not break reasoning
    return ancestors


NO_JAVA = ("HermiT needs Java, and there is no `{java}` on PATH: install Java 17 or later "
           "(e.g. `apt-get install openjdk-17-jre-headless`)")


def _run_hermit(ntriples: bytes, namespace: str) -> dict[str, list[str]]:
    import owlready2

    if shutil.which(owlready2.JAVA_EXE) is None:
        raise OntologyError(NO_JAVA.format(java=owlready2.JAVA_EXE))
    world = owlready2.World()
    with tempfile.NamedTemporaryFile(suffix=".nt") as f:
        f.write(ntriples)
        f.flush()
        try:
            onto = world.get_ontology(f"file://{f.name}").load(format="ntriples")
        except Exception as exc:  # owlready2 raises bare parser errors
            raise OntologyError(f"owlready2 could not load the ontology: {exc}") from exc
    try:
        with onto:
            owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    except owlready2.OwlReadyInconsistentOntologyError as exc:
        raise OntologyError("HermiT: the ontology is inconsistent") from exc
    except owlready2.base.OwlReadyJavaError as exc:
        raise OntologyError(f"HermiT failed: {exc}") from exc
    except FileNotFoundError as exc:  # Java vanished between the check and the run
        raise OntologyError(NO_JAVA.format(java=owlready2.JAVA_EXE)) from exc
    nothing = owlready2.Nothing
    result: dict[str, list[str]] = {}
    for cls in world.classes():
        iri = cls.iri
        if not iri.startswith(namespace):
            continue
        if nothing in cls.equivalent_to:
            raise OntologyError(f"HermiT: class {cls.name} is unsatisfiable")
        names = sorted(
            a.iri[len(namespace):]
            for a in cls.ancestors(include_self=True)
            if isinstance(a, owlready2.ThingClass) and a.iri.startswith(namespace)
        )
        result[iri[len(namespace):]] = names
    world.close()
    return result
