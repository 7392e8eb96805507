"""A fleet: 2 API processes × 2 `oxigraph serve` stores, homes on both; concurrent writers lose no acknowledged write."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import httpx
import pyoxigraph as ox
import pytest
from api_fixtures import TOKEN, start_oxigraph, stop
from test_api_scaleout import serve

from semantic_twin import errors as E
from semantic_twin.client import TwinClient
from semantic_twin.fleet import DIRECTORY_GRAPH, STORED_ON, FleetStore
from semantic_twin.ontology import Ontology
from semantic_twin.store_url import open_store
from semantic_twin.world import World
from semantic_twin.world.scene import bundled_scene

HOMES = ["paper_lab", "lab2", "lab3", "lab4"]
NS = "https://w3id.org/semantic-twin/home/"


def _ask(url: str, query: str) -> bool:
    r = httpx.get(url + "/query", params={"query": query}, headers={"Accept": "application/sparql-results+json"})
    return r.json()["boolean"]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory, ontology: Ontology) -> Iterator[tuple[list[str], list[str]]]:
    servers = [start_oxigraph(tmp_path_factory.mktemp(f"fleet-store{i}")) for i in range(2)]
    stores = [url for _, url in servers]
    procs = []
    try:
        world = World(open_store(url=",".join(stores)), ontology)
        for home in HOMES:  # placed by the rule: the store with the fewest homes, ties to the first
            scene = bundled_scene("paper_lab").replace(b"home/paper_lab", f"home/{home}".encode())
            world.load_scene(scene, home=home, fmt=ox.RdfFormat.TURTLE)
        world.close()
        cache = tmp_path_factory.mktemp("fleet-cache")
        for _ in range(2):
            proc, url = serve(",".join(stores), cache)
            procs.append((proc, url))
        yield stores, [url for _, url in procs]
    finally:
        for proc, _ in procs:
            stop(proc)
        for proc, _ in servers:
            stop(proc)


def test_homes_are_placed_by_the_rule_and_the_directory_says_where(fleet, ontology: Ontology) -> None:
    stores, _ = fleet
    for k, home in enumerate(HOMES):
        holder, other = stores[k % 2], stores[1 - k % 2]
        assert _ask(holder, f"ASK {{ GRAPH <{NS}{home}> {{ <{NS}{home}/cup> ?p ?o }} }}")
        assert not _ask(other, f"ASK {{ GRAPH <{NS}{home}> {{ ?s ?p ?o }} }}")
        assert _ask(stores[0], f'ASK {{ GRAPH <{DIRECTORY_GRAPH}> {{ <{NS}{home}> <{STORED_ON}> "{holder}" }} }}')
    # another process reading the directory finds the same homes (nothing kept in the process)
    fresh = World(FleetStore([open_store(url=u) for u in stores], stores), ontology)
    assert fresh.homes() == sorted(HOMES)
    assert fresh.get("lab2", "cup").relations.on_top_of == "table2"


def test_every_home_answers_from_either_process(fleet) -> None:
    _, apis = fleet
    for url in apis:
        assert httpx.get(url + "/homes").json()["homes"] == sorted(HOMES)
        with TwinClient(url) as c:
            for home in HOMES:
                assert c.get(home, "cup").relations.on_top_of == "table2"
                assert c.query("ASK { ?o :canBeHeatedBy ?h }", home=home)


def test_concurrent_writers_on_both_processes_and_stores_lose_no_acknowledged_write(fleet) -> None:
    _, apis = fleet
    acked: list[tuple[str, str]] = []
    errors: list[BaseException] = []
    lock = threading.Lock()

    def write(url: str, home: str, tag: str) -> None:
        try:
            with TwinClient(url, token=TOKEN) as c:
                for i in range(6):
                    oid = f"{tag}_{i}"
                    for _ in range(30):
                        try:
                            c.add(home, id=oid, cls="Apple", pose={"x": 0.5 + 0.1 * i, "y": -0.5, "z": 0.0},
                                  size={"x": 0.05, "y": 0.05, "z": 0.05})
                        except E.StoreError:  # another writer wrote meanwhile: nothing was written, retry
                            continue
                        except E.DuplicateObjectError:  # an earlier try landed after all
                            pass
                        with lock:
                            acked.append((home, oid))
                        break
        except BaseException as exc:  # surfaced by the assertion below
            errors.append(exc)

    # Each of the first two homes (one per store) gets writers from both processes at once.
    jobs = [(url, home, f"p{p}_{home}") for p, url in enumerate(apis) for home in HOMES[:2]]
    threads = [threading.Thread(target=write, args=job) for job in jobs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(180)
    assert not errors, errors
    assert len(acked) == len(jobs) * 6
    for url in apis:
        with TwinClient(url) as c:
            for home in HOMES[:2]:
                have = {o.id for o in c.objects(home, cls="Apple")}
                assert {oid for h, oid in acked if h == home} <= have
