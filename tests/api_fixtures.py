"""Fixtures for the API tests: a real uvicorn server on 127.0.0.1 over an embedded or a remote world.

Import the fixtures into a test module with `from api_fixtures import *  # noqa: F401,F403`.
The remote backend is an `oxigraph serve` process of its own (conftest's `api_oxigraph`, not its
`oxigraph_server`, which other tests clear with DROP ALL).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest
import uvicorn
from servers import free_port, start_oxigraph, stop, wait_http  # noqa: F401  (re-exported to test modules)

from api.app import create_app
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore, RemoteStore
from semantic_twin.world import World

TOKEN = "test-token-5f3a"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


class UvicornThread:
    """uvicorn serving an app from a background thread of the test process."""

    def __init__(self, app: Any) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning",
                                                    access_log=False, lifespan="off"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> UvicornThread:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)


@dataclass
class Api:
    """A running API: its base URL, the world behind it, and the backend name."""

    url: str
    world: World
    backend: str
    app: Any

    def client(self, **kw: Any) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=30.0, **kw)


def snapshot(world: World) -> frozenset[tuple[str, str, str, str]]:
    """Every quad of every named graph, as strings (to assert that a refused request changed nothing)."""
    rows = world.store.query("SELECT ?g ?s ?p ?o WHERE { GRAPH ?g { ?s ?p ?o } }")
    return frozenset((str(r["g"]), str(r["s"]), str(r["p"]), str(r["o"])) for r in rows)


@pytest.fixture(scope="session")
def api_ontology(tmp_path_factory: pytest.TempPathFactory) -> Ontology:
    return Ontology.bundled(cache_dir=tmp_path_factory.mktemp("api-reasoning-cache"))


def make_world(backend: str, ontology: Ontology, request: pytest.FixtureRequest) -> World:
    if backend == "embedded":
        store: Any = EmbeddedStore(None)
    else:
        store = RemoteStore(request.getfixturevalue("api_oxigraph"))
        store.update("DROP ALL")
    world = World(store, ontology)
    world.load_bundled_scene("paper_lab")
    return world


@pytest.fixture(scope="module", params=["embedded", "remote"])
def api(request: pytest.FixtureRequest, api_ontology: Ontology) -> Iterator[Api]:
    """The API over the paper lab on each backend, served by uvicorn on a free loopback port."""
    world = make_world(request.param, api_ontology, request)
    app = create_app(world, token=TOKEN, query_timeout_s=float(os.environ.get("TWIN_TEST_QUERY_TIMEOUT", "10")))
    with UvicornThread(app) as server:
        yield Api(server.url, world, request.param, app)
    world.close()


__all__ = ["TOKEN", "AUTH", "Api", "UvicornThread", "api", "api_ontology", "free_port",
           "make_world", "snapshot", "start_oxigraph", "stop", "wait_http"]
