"""REST API through httpx against a real uvicorn server, on the embedded and the remote backend."""

from __future__ import annotations

import json

import httpx
import pytest

from api.app import create_app
from api_fixtures import *  # noqa: F401,F403
from api_fixtures import AUTH, TOKEN, Api, UvicornThread, snapshot

OBJECT_KEYS = {"id", "class", "types", "affordances", "pose", "size", "state", "relations", "room"}
NEW_CUP = {"id": "cup9", "class": "Cup", "pose": {"x": 3.0, "y": -3.3, "z": 0.75, "yaw": 0.0},
           "size": {"x": 0.08, "y": 0.08, "z": 0.1}}


@pytest.fixture
def http(api: Api):
    with api.client() as c:
        yield c


def test_health_and_homes(http: httpx.Client, api: Api) -> None:
    assert http.get("/health").json()["status"] == "ok"
    assert http.get("/homes").json() == {"default": "paper_lab", "homes": ["paper_lab"]}
    home = http.get("/homes/paper_lab").json()
    assert home["rooms"][0]["id"] == "lab" and home["objects"] == 24
    r = http.get("/homes/nowhere")
    assert r.status_code == 404 and "nowhere" in r.json()["detail"]
    assert http.get("/docs").status_code == 200
    assert "/homes/{home}/objects" in http.get("/openapi.json").json()["paths"]


def test_object_shape(http: httpx.Client) -> None:
    cup = http.get("/objects/cup").json()
    assert OBJECT_KEYS <= set(cup)
    assert cup["class"] == "Cup" and "Container" in cup["types"] and "Pickable" in cup["affordances"]
    assert set(cup["pose"]) == {"x", "y", "z", "yaw"} and set(cup["size"]) == {"x", "y", "z"}
    assert cup["relations"]["onTopOf"] == "table2" and cup["room"] == "lab"
    assert cup["state"]["isFilled"] is True
    assert cup["canBeHeatedBy"] == ["microwave"]
    assert http.get("/homes/paper_lab/objects/cup").json() == cup


def test_filters(http: httpx.Client, api: Api) -> None:
    def ids(**params: object) -> list[str]:
        r = http.get("/objects", params=params)
        assert r.status_code == 200, r.text
        return [o["id"] for o in r.json()["objects"]]

    world = api.world
    assert ids(affordance="Heatable") == [o.id for o in world.objects("paper_lab", affordance="Heatable")]
    assert "microwave" in ids(affordance="Heatable")
    assert set(ids(affordance="Openable", isOpen="false")) == {"book", "fridge", "kettle", "laptop", "microwave", "milk"}
    assert ids(**{"class": "Container"}) == [o.id for o in world.objects("paper_lab", cls="Container")]
    assert {"cup", "mug"} <= set(ids(**{"class": "Container"}))  # subclasses included
    assert ids(inside="fridge") == ["milk", "tomato"]
    assert set(ids(onTopOf="table1")) == {"kettle", "microwave", "mug", "pot"}
    assert ids(temperature="Cold") == ["milk", "tomato"]
    assert ids(room="lab", limit=3, offset=1) == [o.id for o in world.objects("paper_lab")][1:4]
    assert http.get("/objects", params={"limit": 2}).json()["total"] == 24


@pytest.mark.parametrize("params, status", [
    ({"isopen": "false"}, 422),         # unknown filter, not silently ignored
    ({"affordance": "Flying"}, 422),    # unknown class
    ({"inside": "nothing"}, 404),
    ({"isOpen": "maybe"}, 422),
    ({"openness": "nan"}, 422),
    ({"limit": -1}, 422),
])
def test_bad_filters(http: httpx.Client, params: dict, status: int) -> None:
    r = http.get("/objects", params=params)
    assert r.status_code == status, r.text
    assert r.json()["detail"]


def test_planning_questions(http: httpx.Client, api: Api) -> None:
    w = api.world
    heaters = http.get("/objects/cup/heaters").json()
    assert [a["id"] for a in heaters["appliances"]] == [a.id for a in w.heaters_for("paper_lab", "cup")] == ["microwave"]
    assert [a["id"] for a in http.get("/objects/milk/coolers").json()["appliances"]] == ["fridge"]
    heatable = http.get("/heatable").json()["items"]
    assert [(i["object"]["id"], [a["id"] for a in i["appliances"]]) for i in heatable] == \
        [(o.id, [a.id for a in agents]) for o, agents in w.heatable("paper_lab")]
    coolable = http.get("/homes/paper_lab/coolable").json()["items"]
    assert len(coolable) == len(w.coolable("paper_lab"))
    closed = http.get("/closed-receptacles").json()["items"]
    assert [(i["object"]["id"], [c["id"] for c in i["contents"]]) for i in closed] == \
        [("fridge", ["milk", "tomato"]), ("microwave", [])]
    assert [o["id"] for o in http.get("/objects/fridge/contents").json()["contents"]] == ["milk", "tomato"]
    check = http.get("/objects/cup/check/fridge").json()
    assert check["possible"] is False and "Heatable" in check["reason"]
    assert http.get("/objects/milk/check/fridge", params={"mode": "cool"}).json()["possible"] is True
    assert http.get("/objects/ghost/heaters").status_code == 404


def test_write_cycle(http: httpx.Client, api: Api) -> None:
    r = http.post("/objects", json=NEW_CUP, headers=AUTH)
    assert r.status_code == 201, r.text
    assert r.json()["relations"]["onTopOf"] == "table2"
    try:
        assert http.get("/objects/cup9").json()["class"] == "Cup"
        assert api.world.get("paper_lab", "cup9").cls == "Cup"
        r = http.post("/objects", json=NEW_CUP, headers=AUTH)
        assert r.status_code == 409 and r.json()["error"] == "DuplicateObjectError"
        # PATCH: move it into the fridge's cavity and fill it
        r = http.patch("/objects/cup9", json={"pose": {"x": 1.07, "y": -3.6, "z": 0.5}, "state": {"isFilled": True}},
                       headers=AUTH)
        assert r.status_code == 200, r.text
        assert r.json()["relations"]["inside"] == "fridge" and r.json()["state"]["isFilled"] is True
        assert "cup9" in [o["id"] for o in http.get("/objects/fridge/contents").json()["contents"]]
        # The read shape may be sent back as is (derived fields are ignored)
        full = http.get("/objects/cup9").json()
        full["pose"]["x"] = 3.1
        full["pose"]["y"] = -3.3
        full["pose"]["z"] = 0.75
        r = http.patch("/objects/cup9", json=full, headers=AUTH)
        assert r.status_code == 200, r.text
        assert r.json()["relations"]["onTopOf"] == "table2"
    finally:
        r = http.delete("/objects/cup9", headers=AUTH)
    assert r.status_code == 204
    assert http.get("/objects/cup9").status_code == 404


def test_patch_with_only_x_and_y_keeps_z_and_yaw(http: httpx.Client, api: Api) -> None:
    cup = dict(NEW_CUP, pose={"x": 3.0, "y": -3.3, "z": 0.75, "yaw": 0.5})
    assert http.post("/objects", json=cup, headers=AUTH).status_code == 201
    try:
        r = http.patch("/objects/cup9", json={"pose": {"x": 3.1, "y": -3.35}}, headers=AUTH)
        assert r.status_code == 200, r.text
        pose = r.json()["pose"]
        assert (pose["x"], pose["y"]) == pytest.approx((3.1, -3.35))
        assert (pose["z"], pose["yaw"]) == pytest.approx((0.75, 0.5))  # not dropped to the floor
        assert r.json()["relations"]["onTopOf"] == "table2"
        assert api.world.get("paper_lab", "cup9").pose.z == pytest.approx(0.75)
        # Only z given: x, y and yaw stay.
        pose = http.patch("/objects/cup9", json={"pose": {"z": 0.8}}, headers=AUTH).json()["pose"]
        assert (pose["x"], pose["y"], pose["z"], pose["yaw"]) == pytest.approx((3.1, -3.35, 0.8, 0.5))
    finally:
        http.delete("/objects/cup9", headers=AUTH)


def _refused(http: httpx.Client, api: Api, method: str, path: str, status: int, **kw: object) -> dict:
    before = snapshot(api.world)
    r = http.request(method, path, **kw)  # type: ignore[arg-type]
    assert r.status_code == status, r.text
    body = r.json()
    assert body["detail"], body
    assert snapshot(api.world) == before, "a refused request changed the store"
    return body


@pytest.mark.parametrize("case", [
    "no-token", "wrong-token", "malformed-json", "nan", "infinity", "unknown-field", "invalid-state",
    "unknown-class", "huge-size", "negative-size", "bad-id", "patch-unknown", "delete-unknown", "patch-bad-state",
    "patch-class", "unknown-home", "string-number",
])
def test_bad_writes_change_nothing(http: httpx.Client, api: Api, case: str) -> None:
    cup = dict(NEW_CUP)
    js = {"Content-Type": "application/json", **AUTH}
    cases = {
        "no-token": ("POST", "/objects", 401, {"json": cup}),
        "wrong-token": ("POST", "/objects", 401, {"json": cup, "headers": {"Authorization": "Bearer nope"}}),
        "malformed-json": ("POST", "/objects", 422, {"content": b'{"id": "x", ', "headers": js}),
        "nan": ("POST", "/objects", 422, {"content": json.dumps({**cup, "pose": {"x": float("nan"), "y": 0}}),
                                          "headers": js}),
        "infinity": ("POST", "/objects", 422, {"content": b'{"id":"c","class":"Cup","pose":{"x":Infinity,"y":0},'
                                                          b'"size":{"x":1,"y":1,"z":1}}', "headers": js}),
        "unknown-field": ("POST", "/objects", 422, {"json": {**cup, "colour": "red"}, "headers": AUTH}),
        "invalid-state": ("POST", "/objects", 422, {"json": {**cup, "state": {"isOpen": True}}, "headers": AUTH}),
        "unknown-class": ("POST", "/objects", 422, {"json": {**cup, "class": "Dragon"}, "headers": AUTH}),
        "huge-size": ("POST", "/objects", 422, {"json": {**cup, "size": {"x": 1e9, "y": 1, "z": 1}}, "headers": AUTH}),
        "negative-size": ("POST", "/objects", 422, {"json": {**cup, "size": {"x": -1, "y": 1, "z": 1}},
                                                    "headers": AUTH}),
        "bad-id": ("POST", "/objects", 422, {"json": {**cup, "id": "9 lives"}, "headers": AUTH}),
        "patch-unknown": ("PATCH", "/objects/ghost", 404, {"json": {"state": {"isOpen": True}}, "headers": AUTH}),
        "delete-unknown": ("DELETE", "/objects/ghost", 404, {"headers": AUTH}),
        "patch-bad-state": ("PATCH", "/objects/cup", 422, {"json": {"state": {"isOpen": True}}, "headers": AUTH}),
        "patch-class": ("PATCH", "/objects/cup", 422, {"json": {"class": "Mug"}, "headers": AUTH}),
        "unknown-home": ("POST", "/homes/atlantis/objects", 404, {"json": cup, "headers": AUTH}),
        "string-number": ("POST", "/objects", 422, {"json": {**cup, "pose": {"x": "1", "y": 0}}, "headers": AUTH}),
    }
    method, path, status, kw = cases[case]
    _refused(http, api, method, path, status, **kw)


def test_body_over_one_megabyte(http: httpx.Client, api: Api) -> None:
    big = json.dumps({**NEW_CUP, "label": "x" * (1 << 20)}).encode()
    body = _refused(http, api, "POST", "/objects", 413, content=big,
                    headers={"Content-Type": "application/json", **AUTH})
    assert "1048576" in body["detail"]

    def chunks():  # no Content-Length: the limit is enforced on the streamed body too
        for _ in range(20):
            yield b" " * 65536

    _refused(http, api, "POST", "/objects", 413, content=chunks(), headers={"Content-Type": "application/json", **AUTH})


def test_no_token_configured_refuses_writes(api: Api) -> None:
    app = create_app(api.world, token=None)
    with UvicornThread(app) as server, httpx.Client(base_url=server.url) as c:
        before = snapshot(api.world)
        for headers in ({}, AUTH):
            r = c.post("/objects", json=NEW_CUP, headers=headers)
            assert r.status_code == 403 and "token" in r.json()["detail"]
        r = c.post("/sparql/update", data={"update": "DELETE WHERE { ?o <x:y> ?z }"}, headers=AUTH)
        assert r.status_code == 403
        assert snapshot(api.world) == before
        assert c.get("/objects/cup").status_code == 200  # reads stay open


def test_auth_reads(api: Api) -> None:
    app = create_app(api.world, token=TOKEN, auth_reads=True)
    with UvicornThread(app) as server, httpx.Client(base_url=server.url) as c:
        assert c.get("/health").status_code == 200
        for path in ("/objects", "/objects/cup", "/heatable", "/homes", "/sparql?query=ASK%7B%7D"):
            r = c.get(path)
            assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer"), path
            assert c.get(path, headers=AUTH).status_code == 200, path
    with pytest.raises(ValueError):
        create_app(api.world, token=None, auth_reads=True)
