"""Shared fixtures: a World on the embedded store and on a real `oxigraph serve` (remote backend)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from ros import rosmaster  # noqa: F401 (the fixture of the ROS 1 tests)
from servers import start_oxigraph, start_virtuoso, stop

from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore, RemoteStore, Store
from semantic_twin.virtuoso import VirtuosoStore
from semantic_twin.world import World


@pytest.fixture(scope="session")
def ontology(tmp_path_factory: pytest.TempPathFactory) -> Ontology:
    """The bundled ontology, classified once per test session."""
    return Ontology.bundled(cache_dir=tmp_path_factory.mktemp("reasoning-cache"))


@pytest.fixture(scope="session")
def oxigraph_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real `oxigraph serve` on 127.0.0.1; yields its base URL."""
    proc, url = start_oxigraph(tmp_path_factory.mktemp("oxigraph"))
    yield url
    stop(proc)


@pytest.fixture(scope="session")
def api_oxigraph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The API tests' own `oxigraph serve` (api_fixtures' remote backend); yields its base URL.

    Here, not in api_fixtures: each module that star-imports a fixture gets its own copy of it, and a
    session fixture there started one server per module, all running until the session ended.
    """
    proc, url = start_oxigraph(tmp_path_factory.mktemp("api-oxigraph"))
    yield url
    stop(proc)


@pytest.fixture(scope="session")
def virtuoso_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real Virtuoso 7 on 127.0.0.1; yields its HTTP base URL."""
    proc, url = start_virtuoso(tmp_path_factory.mktemp("virtuoso"))
    yield url
    stop(proc, timeout=30)


def clear_twin_graphs(store: Store) -> None:
    """Drop every graph of the twin's namespaces (not DROP ALL: Virtuoso keeps its own graphs in the store)."""
    rows = store.query("SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } "
                       "FILTER(STRSTARTS(STR(?g), 'https://w3id.org/semantic-twin/')) }")
    for r in rows:  # type: ignore[union-attr]
        store.update(f"DROP SILENT GRAPH <{r['g'].value}>")


@pytest.fixture(params=["embedded", "remote", "virtuoso"])
def world(request: pytest.FixtureRequest, ontology: Ontology) -> Iterator[World]:
    """An empty World on each backend: in-memory pyoxigraph, a real oxigraph server and a real Virtuoso (cleared)."""
    if request.param == "embedded":
        store = EmbeddedStore(None)
    elif request.param == "remote":
        url = request.getfixturevalue("oxigraph_server")
        store = RemoteStore(url)
        store.update("DROP ALL")
    else:
        store = VirtuosoStore(request.getfixturevalue("virtuoso_server"))
        clear_twin_graphs(store)
    w = World(store, ontology)
    yield w
    w.close()


@pytest.fixture
def lab(world: World) -> World:
    """A World holding the paper lab."""
    world.load_bundled_scene("paper_lab")
    return world


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--soak", action="store_true", default=False,
                     help="run the long variants of the stress tests (e.g. 30 SIGKILL rounds instead of 3)")


def pytest_runtest_logfinish(nodeid: str, location: tuple) -> None:
    """With ST_RSS_LOG=FILE, append each test's id and the test process's resident memory after it (finding leaks)."""
    path = os.environ.get("ST_RSS_LOG")
    if path:
        with open("/proc/self/status") as f:
            rss_kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
        with open(path, "a") as out:
            out.write(f"{rss_kb}\t{nodeid}\n")
