"""REST for whole homes: create, load a Turtle scene, import AI2-THOR metadata, delete; refusals change nothing."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from api.app import create_app
from api.auth import Principal
from api_fixtures import AUTH, TOKEN, UvicornThread, api_ontology, snapshot  # noqa: F401
from semantic_twin.ontology import Ontology
from semantic_twin.store import EmbeddedStore
from semantic_twin.world import World

SCOPED = {"Authorization": "Bearer scoped-token-abcdef0123"}
THOR = json.loads((Path(__file__).parent / "data" / "thor_kitchen.json").read_text())
SCENE = (Path(__file__).parents[1] / "ontology" / "scenes" / "paper_lab.ttl").read_bytes()
TTL = {"Content-Type": "text/turtle"}
KITCHEN = {"id": "kitchen", "class": "Room", "label": "Kitchen", "bounds": [-5.0, -5.0, 5.0, 5.0]}


@pytest.fixture(scope="module")
def world(api_ontology: Ontology) -> Iterator[World]:  # noqa: F811
    w = World(EmbeddedStore(), api_ontology)
    w.load_bundled_scene("paper_lab")
    yield w
    w.close()


@pytest.fixture(scope="module")
def http(world: World) -> Iterator[httpx.Client]:
    scoped = [("scoped-token-abcdef0123", Principal("guest", frozenset({"guest_home"}), frozenset({"read", "write"})))]
    app = create_app(world, token=TOKEN, scoped_tokens=scoped, query_timeout_s=10.0)
    with UvicornThread(app) as server, httpx.Client(base_url=server.url, timeout=60) as c:
        yield c
    app.state.query_runner.close()


def _refused(http: httpx.Client, world: World, method: str, path: str, status: int, **kw: object) -> dict:
    before = snapshot(world)
    r = http.request(method, path, **kw)  # type: ignore[arg-type]
    assert r.status_code == status, r.text
    body = r.json()
    assert body["error"] and body["detail"], body
    assert snapshot(world) == before, "a refused request changed the store"
    return body


def test_create_import_and_delete_a_home(http: httpx.Client, world: World) -> None:
    r = http.post("/homes", json={"id": "flat2", "label": "Second flat", "rooms": [KITCHEN]}, headers=AUTH)
    assert r.status_code == 201, r.text
    assert r.json() == {"id": "flat2", "label": "Second flat", "objects": 0, "rooms": [KITCHEN]}
    try:
        assert "flat2" in http.get("/homes").json()["homes"]
        r = http.put("/homes/flat2/thor", json=THOR, headers=AUTH)
        assert r.status_code == 200, r.text
        assert r.json()["objects"] == len(THOR["objects"]) == len(world.objects("flat2"))
        # A second import into the now populated home is refused.
        _refused(http, world, "PUT", "/homes/flat2/thor", 409, json=THOR, headers=AUTH)
    finally:
        r = http.delete("/homes/flat2", headers=AUTH)
    assert r.status_code == 204
    assert "flat2" not in world.homes()
    assert http.get("/homes/flat2").status_code == 404


def test_load_a_turtle_scene(http: httpx.Client, world: World) -> None:
    _refused(http, world, "PUT", "/homes/paper_lab/scene", 409, content=SCENE, headers={**AUTH, **TTL})
    world.drop_home("paper_lab")
    try:
        r = http.put("/homes/paper_lab/scene", content=SCENE, headers={**AUTH, **TTL})
        assert r.status_code == 201, r.text
        assert r.json()["objects"] == 24 and r.json()["rooms"][0]["id"] == "lab"
    finally:
        if "paper_lab" not in world.homes():
            world.load_bundled_scene("paper_lab")
    assert http.get("/objects/cup").json()["relations"]["onTopOf"]


@pytest.mark.parametrize("case", [
    "no-token", "wrong-token", "scoped-other-home", "bad-id", "duplicate", "duplicate-rooms", "unknown-field",
    "nan-bounds", "not-json",
])
def test_bad_home_creation_changes_nothing(http: httpx.Client, world: World, case: str) -> None:
    new = {"id": "flat3", "rooms": [KITCHEN]}
    cases: dict[str, tuple[int, dict]] = {
        "no-token": (401, {"json": new}),
        "wrong-token": (401, {"json": new, "headers": {"Authorization": "Bearer nope-nope-nope"}}),
        "scoped-other-home": (403, {"json": new, "headers": SCOPED}),
        "bad-id": (422, {"json": {"id": "9 lives"}, "headers": AUTH}),
        "duplicate": (409, {"json": {"id": "paper_lab"}, "headers": AUTH}),
        "duplicate-rooms": (422, {"json": {"id": "flat3", "rooms": [KITCHEN, KITCHEN]}, "headers": AUTH}),
        "unknown-field": (422, {"json": {**new, "floors": 2}, "headers": AUTH}),
        "nan-bounds": (422, {"content": '{"id": "flat3", "rooms": [{"id": "k", "bounds": [NaN, 0, 1, 1]}]}',
                             "headers": {**AUTH, "Content-Type": "application/json"}}),
        "not-json": (415, {"content": "id=flat3", "headers": {**AUTH, "Content-Type": "text/plain"}}),
    }
    status, kw = cases[case]
    _refused(http, world, "POST", "/homes", status, **kw)


def test_scoped_token_writes_its_own_home_only(http: httpx.Client, world: World) -> None:
    assert http.post("/homes", json={"id": "guest_home"}, headers=SCOPED).status_code == 201
    _refused(http, world, "DELETE", "/homes/paper_lab", 403, headers=SCOPED)
    assert http.delete("/homes/guest_home", headers=SCOPED).status_code == 204
    assert "guest_home" not in world.homes()


@pytest.mark.parametrize("case", [
    "no-token", "thor-populated-home", "wrong-type", "not-turtle", "doctype", "other-home-iri", "thor-unknown-type",
    "thor-unknown-home", "thor-no-objects", "delete-unknown", "delete-no-token",
])
def test_bad_scene_import_and_delete_change_nothing(http: httpx.Client, world: World, case: str) -> None:
    world.create_home("empty1")
    try:
        cases: dict[str, tuple[str, str, int, dict]] = {
            "no-token": ("PUT", "/homes/new1/scene", 401, {"content": SCENE, "headers": TTL}),
            "thor-populated-home": ("PUT", "/homes/paper_lab/thor", 422, {"json": THOR, "headers": AUTH}),
            "wrong-type": ("PUT", "/homes/new1/scene", 415, {"content": SCENE,
                                                             "headers": {**AUTH, "Content-Type": "text/plain"}}),
            "not-turtle": ("PUT", "/homes/new1/scene", 422, {"content": b"this is { not turtle",
                                                             "headers": {**AUTH, **TTL}}),
            "doctype": ("PUT", "/homes/new1/scene", 400, {"content": b'<!DOCTYPE x [<!ENTITY a "b">]>',
                                                          "headers": {**AUTH, **TTL}}),
            "other-home-iri": ("PUT", "/homes/new1/scene", 422, {"content": SCENE, "headers": {**AUTH, **TTL}}),
            "thor-unknown-type": ("PUT", "/homes/empty1/thor", 422,
                                  {"json": {"objects": [{"objectType": "Spaceship"}]}, "headers": AUTH}),
            "thor-unknown-home": ("PUT", "/homes/nowhere/thor", 404, {"json": THOR, "headers": AUTH}),
            "thor-no-objects": ("PUT", "/homes/empty1/thor", 422, {"json": {"agent": {}}, "headers": AUTH}),
            "delete-unknown": ("DELETE", "/homes/nowhere", 404, {"headers": AUTH}),
            "delete-no-token": ("DELETE", "/homes/paper_lab", 401, {}),
        }
        method, path, status, kw = cases[case]
        _refused(http, world, method, path, status, **kw)
    finally:
        world.drop_home("empty1")
