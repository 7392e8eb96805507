"""Home-scoped /sparql from the query workers' in-memory copies: the same answers as the store, after every write."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pyoxigraph as ox
import pytest

from api.app import create_app
from api.worker_copies import WorkerCopies
from api_fixtures import AUTH, TOKEN, UvicornThread, api_ontology  # noqa: F401
from semantic_twin import codec
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World
from semantic_twin.world.change_log import ChangeLog, Delta

HOME = "paper_lab"
CUP_X = "SELECT ?x WHERE { <cup> :x ?x }"  # relative: resolves in the home
QUERIES = [
    "SELECT ?o ?h WHERE { ?o :canBeHeatedBy ?h }",
    "SELECT DISTINCT ?s ?p ?o WHERE { ?s ?p ?o }",
    "ASK { :Microwave rdfs:subClassOf+ :Heatable }",
    "SELECT ?r ?c WHERE { ?r a :Openable, :Receptacle ; :isOpen ?v . OPTIONAL { ?c :inside ?r } }",
]


@pytest.fixture()
def world(api_ontology: Ontology, tmp_path: Path) -> Iterator[World]:  # noqa: F811
    w = World(EmbeddedStore(tmp_path / "store"), api_ontology)
    w.load_bundled_scene(HOME)
    yield w
    w.close()


@pytest.fixture()
def client(world: World) -> Iterator[httpx.Client]:
    app = create_app(world, token=TOKEN, query_workers=1)  # one worker: every query meets the same copy
    try:
        with UvicornThread(app) as server, httpx.Client(base_url=server.url, headers=AUTH, timeout=60) as c:
            yield c
    finally:
        app.state.query_runner.close()


def ask(c: httpx.Client, query: str, **params: str) -> tuple[str, httpx.Response]:
    """(what answered: "copy" or "store", the response) for a home-scoped query."""
    r = c.get("/sparql", params={"query": query, "home": HOME, **params},
              headers={"Accept": "application/sparql-results+json"})
    assert r.status_code == 200, r.text
    return r.headers["Server-Timing"].split(";")[0], r


def until_copy(c: httpx.Client, query: str = CUP_X) -> httpx.Response:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        source, r = ask(c, query)
        if source == "copy":
            return r
        time.sleep(0.05)
    raise AssertionError("the worker never answered from its copy")


def cup_x(r: httpx.Response) -> float:
    return float(r.json()["results"]["bindings"][0]["x"]["value"])


def rows(r: httpx.Response) -> list:
    doc = r.json()
    if "boolean" in doc:
        return [doc["boolean"]]
    # blank node labels differ between stores: compare them as one label
    return sorted(tuple(sorted((k, "_:b" if v["type"] == "bnode" else v["value"]) for k, v in b.items()))
                  for b in doc["results"]["bindings"])


def test_a_copy_answers_what_the_store_answers_and_follows_every_write(client: httpx.Client, world: World) -> None:
    assert ask(client, CUP_X)[0] == "store"  # the first query misses the copy and starts building it
    until_copy(client)
    graphs = {"default-graph-uri": [codec.home_iri(HOME), codec.ONTOLOGY_GRAPH, codec.INFERRED_GRAPH]}
    for step in range(12):
        x = 3.80 + 0.02 * step
        world.move(HOME, "cup", {"x": x, "y": -1.40, "z": 0.75})
        if step % 4 == 3:  # a SPARQL update is a write too
            r = client.post("/sparql/update", params={"home": HOME},
                            data={"update": "DELETE { ?f :isOpen ?v } INSERT { ?f :isOpen true } "
                                            "WHERE { ?f a :Fridge ; :isOpen ?v }"})
            assert r.status_code == 200, r.text
        source, r = ask(client, CUP_X)
        assert source == "copy" and cup_x(r) == pytest.approx(x)  # the write before it is there
    for q in QUERIES:
        source, from_copy = ask(client, q)
        r = client.get("/sparql", params={"query": q, **graphs}, headers={"Accept": "application/sparql-results+json"})
        assert source == "copy" and r.headers["Server-Timing"].startswith("store")
        assert rows(from_copy) == rows(r) and rows(r), q


def test_a_copy_the_log_cannot_bring_up_to_date_is_rebuilt_and_the_store_answers_meanwhile(
        client: httpx.Client, world: World) -> None:
    until_copy(client)
    world.changes = ChangeLog(keep=2)
    for step in range(5):  # more writes than the server keeps: the copy cannot replay them
        world.move(HOME, "cup", {"x": 3.70 + 0.01 * step, "y": -1.40, "z": 0.75})
    source, r = ask(client, CUP_X)
    assert source == "store" and cup_x(r) == pytest.approx(3.74)
    assert cup_x(until_copy(client)) == pytest.approx(3.74)  # rebuilt from the store at the new revision


def test_queries_that_name_graphs_are_answered_by_the_store(client: httpx.Client) -> None:
    until_copy(client)
    source, r = ask(client, "SELECT ?g WHERE { GRAPH ?g { <cup> ?p ?o } } LIMIT 1")
    assert source == "store" and r.json()["results"]["bindings"]
    assert ask(client, "SELECT ?o FROM <https://w3id.org/semantic-twin/ontology> WHERE { ?o a :Cup }")[0] == "store"


def test_a_home_removed_and_made_again_is_never_answered_from_the_old_copy(client: httpx.Client, world: World) -> None:
    world.create_home("flat", rooms=[])
    world.add("flat", id="mug1", cls="Mug", pose={"x": 1.0, "y": 1.0, "z": 0.8}, size={"x": 0.1, "y": 0.1, "z": 0.1})
    query = {"query": "SELECT ?o WHERE { ?o a :Mug }", "home": "flat"}

    def mugs() -> tuple[str, set[str]]:
        r = client.get("/sparql", params=query, headers={"Accept": "application/sparql-results+json"})
        assert r.status_code == 200, r.text
        return r.headers["Server-Timing"].split(";")[0], {b["o"]["value"] for b in r.json()["results"]["bindings"]}

    deadline = time.monotonic() + 60
    while mugs()[0] != "copy" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert mugs() == ("copy", {codec.object_iri("flat", "mug1")})
    world.drop_home("flat")
    world.create_home("flat", rooms=[])
    world.add("flat", id="mug2", cls="Mug", pose={"x": 1.0, "y": 1.0, "z": 0.8}, size={"x": 0.1, "y": 0.1, "z": 0.1})
    for _ in range(5):
        assert mugs()[1] == {codec.object_iri("flat", "mug2")}


def _graphs(home_triples: int) -> ox.Store:
    """A memory store with a home graph of about `home_triples` triples and its revision."""
    store, g = ox.Store(), ox.NamedNode(codec.home_iri("h"))
    store.add(ox.Quad(g, ox.NamedNode(codec.REVISION), ox.Literal("r1"), g))
    for i in range(home_triples - 1):
        store.add(ox.Quad(ox.NamedNode(f"{codec.home_iri('h')}/o{i}"), ox.NamedNode(codec.TWIN + "n"),
                          ox.Literal(str(i)), g))
    return store


def _usable_after_build(copies: WorkerCopies, source: ox.Store, spec: dict, wait_s: float = 30) -> object:
    """What `usable` gives once its build (started by the first miss, on a thread) has had up to wait_s."""
    deadline = time.monotonic() + wait_s
    while (copy := copies.usable(source, spec)) is None and time.monotonic() < deadline:
        time.sleep(0.01)
    return copy


def test_a_worker_copies_a_home_only_within_its_budget_and_replays_writes() -> None:
    source = _graphs(50)
    spec = {"home": "h", "revision": "r1", "since": None, "deltas": None}
    assert _usable_after_build(WorkerCopies(budget_triples=10), source, spec, wait_s=1) is None  # too large
    copies = WorkerCopies(budget_triples=100)
    copy = _usable_after_build(copies, source, spec)
    assert copy is not None and copies.revision("h") == "r1"
    fact = f"<{codec.home_iri('h')}/o0> <{codec.TWIN}n> \"moved\" ."
    delta = tuple(Delta("r1", "r2", (f"<{codec.home_iri('h')}/o0> <{codec.TWIN}n> \"0\" .",), (fact,)))
    gap = tuple(Delta("r7", "r8", (), ()))
    assert copies.usable(source, {"home": "h", "revision": "r8", "since": "r1", "deltas": [gap]}) is None
    dropped, copy = copy, _usable_after_build(copies, source, spec)
    assert copy is not None and copy is not dropped  # writes that do not follow a copy: rebuilt, never applied
    same = copies.usable(source, {"home": "h", "revision": "r2", "since": "r1", "deltas": [delta]})
    assert same is copy and copies.revision("h") == "r2"
    assert [s[0].value for s in copy.store.query(f"SELECT ?v WHERE {{ <{codec.home_iri('h')}/o0> ?p ?v }}")] == \
        ["moved"]


def test_the_change_log_gives_the_chain_between_two_revisions_or_nothing() -> None:
    log = ChangeLog(keep=3)
    for old, new in [("a", "b"), ("b", "c"), ("c", "d")]:
        log.append("h", Delta(old, new, (), ()))
    assert [d.new for d in log.between("h", "a", "d") or []] == ["b", "c", "d"]
    assert [d.new for d in log.between("h", "b", "c") or []] == ["c"]
    assert log.between("h", "d", "d") == []
    assert log.between("h", "x", "d") is None and log.between("h", "a", "z") is None
    log.append("h", Delta("d", "e", (), ()))  # "a"→"b" falls out of the log
    assert log.between("h", "a", "e") is None and log.between("h", "b", "e") is not None
    log.append("h", Delta("q", "r", (), ()))  # a write that does not follow restarts the chain
    assert log.between("h", "d", "e") is None and log.between("h", "q", "r") is not None
    log.forget("h")
    assert log.between("h", "q", "r") is None


def test_the_change_log_keeps_no_more_than_its_size_in_characters() -> None:
    log = ChangeLog(max_chars=100)
    log.append("h", Delta("a", "b", ("x" * 40,), ()))
    log.append("h", Delta("b", "c", (), ("y" * 40,)))
    assert log.between("h", "a", "c") is not None
    log.append("h", Delta("c", "d", ("z" * 40,), ()))  # 120 characters: "a"→"b" goes
    assert log.between("h", "a", "d") is None and log.between("h", "b", "d") is not None
    log.append("h", Delta("d", "e", ("w" * 101,), ()))  # larger than the whole log: not kept, chain broken
    assert log.between("h", "d", "e") is None and log.between("h", "b", "d") is None
    log.append("h", Delta("e", "f", (), ()))
    assert log.between("h", "e", "f") is not None

