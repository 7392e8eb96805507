"""REST POST /tasks/feasibility and /tasks/simulate, and the client's feasibility()/simulate() (issue 5)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from api.app import create_app
from api_fixtures import AUTH, TOKEN, UvicornThread
from semantic_twin.client import ApiError, TwinClient
from semantic_twin.errors import UnknownObjectError
from semantic_twin.world import World


@pytest.fixture(scope="module")
def server(ontology) -> Iterator[tuple[str, World]]:
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    with UvicornThread(create_app(world, token=TOKEN)) as srv:
        yield srv.url, world


def test_feasibility_heat_cup_over_rest(server):
    url, _ = server
    r = httpx.post(url + "/tasks/feasibility", json={"action": "heat", "object": "cup"}, timeout=60)
    assert r.status_code == 200
    body = r.json()
    assert body["feasible"] is True and body["appliance"] == "microwave"
    assert [s["action"] for s in body["plan"] if s["action"] != "move_base"] == \
        ["open", "pick", "place", "close", "toggle_on"]
    assert all({"name", "passed", "reason"} <= set(c) for c in body["checks"])
    assert all("action" in s for s in body["plan"])


def test_infeasible_answers_200_with_the_failing_check(server):
    url, _ = server
    body = httpx.post(url + "/tasks/feasibility", json={"action": "heat", "object": "pot", "appliance": "microwave"},
                      timeout=60).json()
    assert body["feasible"] is False and body["failed_check"] == "functional.appliance"
    assert "rule Microwave" in body["reason"]


def test_unknown_objects_and_actions_are_4xx(server):
    url, _ = server
    cases = [({"action": "juggle", "object": "cup"}, 422, "UnknownActionError"),
             ({"action": "pick", "object": "unicorn"}, 404, "UnknownObjectError"),
             ({"action": "heat", "object": "cup", "appliance": "ghost"}, 404, "UnknownObjectError"),
             ({"action": "pick", "object": "cup", "home": "nowhere"}, 404, "UnknownHomeError"),
             ({"action": "pick", "object": "cup", "tool": "knife"}, 422, "UnknownActionError"),
             ({"action": "place", "object": "cup"}, 422, "FeasibilityError"),
             ({"action": "pick"}, 422, None),
             ({"action": "pick", "object": "cup", "colour": "red"}, 422, None)]
    for body, status, error in cases:
        for path in ("/tasks/feasibility", "/tasks/simulate"):
            r = httpx.post(url + path, json=body, timeout=60)
            assert r.status_code == status, (path, body, r.text)
            if error:
                assert r.json()["error"] == error


def test_simulate_then_commit_needs_the_token(server):
    url, world = server
    body = {"action": "heat", "object": "cup"}
    sim = httpx.post(url + "/tasks/simulate", json=body, timeout=120).json()
    assert sim["applied"] and not sim["committed"]
    assert sim["changes"]["cup"]["state"]["temperature"][1] == "Hot"
    assert sim["objects"]["cup"]["relations"]["inside"] == "microwave"
    assert world.get("paper_lab", "cup").relations.on_top_of == "table2"  # the live twin is untouched
    r = httpx.post(url + "/tasks/simulate", json={**body, "commit": True}, timeout=120)
    assert r.status_code == 401
    assert world.get("paper_lab", "cup").relations.on_top_of == "table2"


def test_client_methods(server):
    url, world = server
    with TwinClient(url, token=TOKEN) as tc:
        r = tc.feasibility("pick", "cup", allow_base_motion=False)
        assert r["feasible"] is False and r["proposed_base_pose"] is not None
        assert tc.feasibility("pick", "cup")["plan"][0]["action"] == "move_base"
        with pytest.raises(UnknownObjectError):
            tc.feasibility("pick", "unicorn")
        with pytest.raises(ApiError):
            tc.feasibility("juggle", "cup")
        done = tc.simulate("toggle_on", "desk_lamp", commit=True)
        assert done["committed"] is True
    assert world.get("paper_lab", "desk_lamp").state["isToggledOn"] is True
    assert AUTH  # the fixtures' header is what TwinClient sends


def test_reads_need_the_token_when_the_server_says_so(ontology):
    world = World.open(None, ontology=ontology)
    world.load_bundled_scene("paper_lab")
    body = {"action": "heat", "object": "pot"}
    with UvicornThread(create_app(world, token=TOKEN, auth_reads=True)) as srv:
        assert httpx.post(srv.url + "/tasks/feasibility", json=body, timeout=60).status_code == 401
        assert httpx.post(srv.url + "/tasks/simulate", json=body, timeout=60).status_code == 401
        ok = httpx.post(srv.url + "/tasks/feasibility", json=body, headers=AUTH, timeout=60)
        assert ok.status_code == 200 and ok.json()["feasible"] is False
        done = httpx.post(srv.url + "/tasks/simulate", json={"action": "toggle_on", "object": "desk_lamp",
                                                             "commit": True}, headers=AUTH, timeout=60)
        assert done.status_code == 200 and done.json()["committed"] is True
    assert world.get("paper_lab", "desk_lamp").state["isToggledOn"] is True
